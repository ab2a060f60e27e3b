#pragma once
// `interlock measure RUN.h5`: interlock's definitions of the geometric and statistical
// observables applied to a run file another code wrote in interlock's layout
// (validation/peers/yade_run.py). The file brings the dynamics' own results: the grains at every
// rest state, each grain's contacts and neighbours, Z and C, the normal forces. measure adds, for
// every rest state with a snapshot, η and the surface height, η_bulk, μr (from the previous
// rest state's snapshot), λ, the mean force and C/λ with the force histogram, and rewrites the
// file atomically.

#include <iosfwd>
#include <string>

namespace interlock::commands {

struct MeasureOptions {
  std::string file;
};

/// Exit codes as every command (commands/exit_codes.hpp): 2 for a file without the scene or
/// container it needs, 4 for a file that cannot be read or written.
int measureRun(const MeasureOptions& options, std::ostream& out, std::ostream& err);

}  // namespace interlock::commands
