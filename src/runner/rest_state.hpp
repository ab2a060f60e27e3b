#pragma once
// What `interlock run` measures at a rest state from the grains alone, shared with `interlock
// measure`, which applies the same definitions to another code's run file.

#include <map>
#include <string>
#include <vector>

#include "engine/types.hpp"
#include "io/run_file.hpp"
#include "protocol/run_plan.hpp"

namespace interlock::runner {

/// η and the surface height, η_bulk and its error, as the plan observes them (needs a container).
void measurePacking(const protocol::RunPlan& plan, const std::vector<engine::GrainState>& states,
                    std::map<std::string, double>& values);

/// λ, the mean force and C/λ (meanC NaN: no C/λ) of the grain-grain normal forces (units of
/// mg), and their histogram into the snapshot if there is one.
void measureForces(const std::vector<double>& forcesOverWeight, double meanC, std::map<std::string, double>& values,
                   io::Snapshot* snapshot);

/// The snapshot's child-sphere view for the XDMF file (analysis::childView).
void attachView(io::Snapshot& snapshot, const geometry::GrainShape& shape);

}  // namespace interlock::runner
