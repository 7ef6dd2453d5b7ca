// binpick cell start|pause|resume|stop|ack: the operator's control of a cell's sequencer
// (CellControl on the bus). The sequencer answers each command with a CycleEvent "control"
// that echoes the command's request id; the verb prints that answer and the sequencer's state.
#pragma once

#include <string>

#include "binpick/config/args.hpp"

namespace binpick::cli {

// start, pause, resume, stop or ack.
bool is_cell_control_verb(const std::string& verb);

// Exit code: 0 done (or nothing to do), 1 refused by the sequencer or no sequencer answered,
// 2 usage or config error.
int cell_control(const std::string& verb, config::ArgReader args);

// Their part of `binpick --help`.
extern const char* const cell_control_usage;

}  // namespace binpick::cli
