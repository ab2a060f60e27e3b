#pragma once
// The fill poured in batches ([fill] batch_height > 0): the random column of the fill, cut into
// horizontal slabs; each slab is lowered onto the pile and relaxed to rest before the next, so
// that no grain falls more than about one slab height.

#include <functional>
#include <memory>
#include <vector>

#include "engine/engine.hpp"
#include "protocol/protocol.hpp"
#include "protocol/run_plan.hpp"

namespace interlock::protocol {

struct PourResult {
  std::vector<engine::GrainState> grains;  ///< every grain, at rest (velocities zeroed), in the order poured
  double time = 0.0;                       ///< simulated time at the end (unit: s)
  long steps = 0;
  int batches = 0;
  int batchesAtRest = 0;  ///< batches whose relaxation reached rest (the others stopped at max_time)
  double maxSpeed = 0.0;  ///< fastest material point during the pour (unit: m/s)
};

using EngineMaker = std::function<std::unique_ptr<engine::Engine>(const engine::WorldSpec&)>;

/// The slab index of every grain of the column `world.grains` (sorted bottom up by placement
/// height): grain i belongs to slab floor((z_i − z_0) / batch_height).
std::vector<int> slabsOf(const std::vector<engine::GrainState>& column, double batchHeight);

/// Pour `plan.world.grains` (the fill's column) slab by slab, with the plan's [fill] settings. Before each slab the grains already
/// poured keep their positions and orientations with velocities set to zero (they are at rest),
/// and each new engine starts without contact history. `observer` sees every step.
PourResult pourInBatches(const RunPlan& plan, const EngineMaker& make, const Protocol::StepObserver& observer);

}  // namespace interlock::protocol
