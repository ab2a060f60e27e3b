#pragma once
// `interlock run`: scene -> world -> engine -> protocol -> observables -> HDF5, with a checkpoint
// after every rest state and exact resume. `interlock run` is a thin wrapper around runScene.

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

namespace interlock::commands {

struct RunOptions {
  std::string scenePath;
  std::vector<std::string> overrides;  ///< "section.key=value"
  std::optional<std::string> engine;
  std::optional<long> taps;
  std::optional<std::uint64_t> seed;
  std::string output;                  ///< HDF5 file; default: scene name + ".h5" in the working directory
  bool resume = false;                 ///< continue the run in `output` (a missing file: start it)
  bool force = false;                  ///< replace an existing `output` (otherwise refused)
  /// Start from this run file's last rest state (positions and orientations, velocities set to
  /// zero) instead of the fill; its state is the new run's rest state 0, measured as it is.
  std::string from;
  /// With `from`: keep that state's velocities (a pile in motion, e.g. right after a tap: a run
  /// whose last relaxation was cut at max_time), and relax it to rest as rest state 0, as a fill
  /// is relaxed (checkpointed the same way), its relax_time the time it took.
  bool keepVelocities = false;
  bool outputGiven = false;  ///< -o was on the command line (an empty -o is refused, not defaulted)
  bool progress = true;                ///< progress line on stderr
  /// During the fill (no rest state yet) the run file gets a checkpoint this often, in wall
  /// seconds, so that a kill during the fill loses at most this much work.
  double fillCheckpointSeconds = 10.0;
  std::string version = "unknown";
};

/// Exit codes: 0 done, 2 bad input (scene, options), 3 numerical instability (the last rest
/// state stays in the file), 4 I/O error.
int runScene(const RunOptions& options, std::ostream& out, std::ostream& err);

/// The scene overrides a run applies, in order: the --set list, then engine, taps and seed.
std::vector<std::string> runOverrides(const RunOptions& options);

/// The threads a run of the (resolved) scene steps on, in words: "2 threads" (every engine uses
/// them all; the adaptive choice, engine/thread_choice.hpp, may run fewer for a while).
std::string threadsNote(long threads);

/// The same overrides as a run file records them (attribute `overrides`, one per line).
std::string recordedOverrides(const RunOptions& options);

}  // namespace interlock::commands
