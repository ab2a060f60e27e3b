#pragma once
// The documented exit codes of every command, and the one mapping of an error to them.

#include <exception>

namespace interlock::commands {

enum ExitCode : int {
  kExitOk = 0,
  kExitBadInput = 2,     ///< a scene, an option or a request that cannot be run (nothing is written)
  kExitUnstable = 3,     ///< numerical instability (the completed rest states and /last_good are kept)
  kExitIo = 4,           ///< a file that cannot be read or written, a damaged checkpoint, a full disk
};

/// Bad input (scene::SceneError, std::invalid_argument such as an unknown engine) → 2,
/// protocol::InstabilityError → 3, anything else → 4. Signals exit with 128 + the signal.
int exitCodeFor(const std::exception& error);

}  // namespace interlock::commands
