#pragma once
// `interlock compare SCENE`: both engines on the same scene and seeds, side by side.
#include <iosfwd>
#include <string>
#include <vector>

namespace interlock::commands {

struct CompareOptions {
  std::string scenePath;
  std::vector<std::string> overrides;
  long seeds = 3;
  /// A statistical difference beyond this many combined standard errors fails (exit 1).
  double threshold = 3.0;
  /// Single-collision scenes (no [fill]): final velocities must agree to this relative error.
  double collisionTolerance = 1e-6;
  std::string outputDir = "out/compare";
  /// Use a run file already in outputDir when it is complete and was made from the same scene
  /// text, overrides, engine and seed (so a workflow can run the seeds in parallel first).
  bool reuse = false;
  /// Print one JSON object (the rows, the verdict) on stdout instead of the table; progress on stderr.
  bool json = false;
};

int compare(const CompareOptions& options, std::ostream& out, std::ostream& err);

}  // namespace interlock::commands
