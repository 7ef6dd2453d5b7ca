// Journals that survive a crash at any instruction (DESIGN §6): text appended and fsync'd
// before the caller acts on it, and whole-file replacement through a temporary file and
// rename, so that a crash leaves the old or the new file, never half of one. Both throw
// std::runtime_error naming the file and the system's reason.
#pragma once

#include <string>

namespace binpick::process {

void append_durably(const std::string& path, const std::string& text);
void replace_durably(const std::string& path, const std::string& text);

}  // namespace binpick::process
