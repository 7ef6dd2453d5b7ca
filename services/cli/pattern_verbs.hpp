// `binpick register pattern` trains a shape model on a region of an image and saves it;
// `binpick match` finds saved models in an image. How a user teaches a new part and checks
// that the matcher finds it before a cell exists.
#pragma once

#include "binpick/config/args.hpp"

namespace binpick::cli {

// Both read their options from `args` (the words after the verb); a wrong option or an
// unreadable input file is a usage error (exit code 2). They return the exit code.
int register_pattern(config::ArgReader args);
int match_patterns(config::ArgReader args);

}  // namespace binpick::cli
