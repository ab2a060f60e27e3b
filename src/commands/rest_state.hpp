#pragma once
// What `interlock run` and `interlock measure` keep of a rest state beside its /taps values:
// the observables' snapshot data and the snapshot's child-sphere view.

#include "analysis/registry.hpp"
#include "io/run_file.hpp"

namespace interlock::commands {

/// The observables' per-grain counts, normal forces and their PDF into the snapshot (what they
/// did not measure is left as it is). Leaves `measured`'s columns and profiles in place.
void keepSnapshotData(analysis::Measured&& measured, io::Snapshot& snapshot);

/// The snapshot's child-sphere view for the XDMF file (analysis::childView).
void attachView(io::Snapshot& snapshot, const geometry::GrainShape& shape);

}  // namespace interlock::commands
