#pragma once
// `interlock bench`: time per step of each engine on a stored packing, split by phase.
#include <iosfwd>
#include <string>
#include <vector>

#include "engine/engine.hpp"

namespace interlock::commands {

struct BenchOptions {
  std::vector<std::string> packings;        ///< run files (HDF5); the last snapshot is the packing
  std::vector<std::string> engines = engine::engineNames();
  std::vector<int> threads = {1, 2};
  /// Also time each engine with the adaptive thread choice (WorldSpec::adaptiveThreads) over
  /// the most threads of `threads`; the fixed counts are always timed without it.
  bool adaptive = false;
  long steps = 2000;                        ///< timed steps per configuration (after 200 warm-up steps)
  bool json = false;
  std::vector<std::string> overrides;       ///< "section.key=value" applied to each packing's scene
};

int bench(const BenchOptions& options, std::ostream& out, std::ostream& err);

}  // namespace interlock::commands
