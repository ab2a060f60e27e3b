#include "commands/rest_state.hpp"

#include "analysis/coordination.hpp"

namespace interlock::commands {

void keepSnapshotData(analysis::Measured&& m, io::Snapshot& snap) {
  if (!m.contacts.empty()) {
    snap.contacts = std::move(m.contacts);
    snap.neighbours = std::move(m.neighbours);
  }
  if (m.forcesObserved) {
    snap.forcesObserved = true;
    snap.normalForcesOverWeight = std::move(m.normalForcesOverWeight);
    snap.histogramEdges = std::move(m.histogramEdges);
    snap.histogramDensity = std::move(m.histogramDensity);
  }
}

void attachView(io::Snapshot& snap, const geometry::GrainShape& shape) {
  analysis::ChildView view = analysis::childView(shape, snap.grains);
  snap.childPositions = std::move(view.positions);
  snap.axes = std::move(view.axes);
}

}  // namespace interlock::commands
