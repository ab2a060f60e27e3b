#include "runner/rest_state.hpp"

#include <cmath>
#include <tuple>

#include "analysis/coordination.hpp"
#include "analysis/observables.hpp"
#include "scene/scene.hpp"

namespace interlock::runner {

void measurePacking(const protocol::RunPlan& plan, const std::vector<engine::GrainState>& states,
                    std::map<std::string, double>& v) {
  const engine::WorldSpec& world = plan.world;
  const protocol::ObservableSet& observe = plan.observables;
  if (!world.container || !(observe.eta || observe.etaBulk)) return;
  const analysis::PackingFraction p = analysis::packingFraction(world.shape, states, *world.container);
  if (observe.eta) {
    v[scene::observable::kEta] = p.eta;
    v["surface_height"] = p.surfaceHeight;
  }
  if (observe.etaBulk) {
    const auto b = analysis::bulkPackingFraction(world.shape, states, *world.container, p.surfaceHeight);
    v[scene::observable::kEtaBulk] = b.eta;
    v["eta_bulk_error"] = b.standardError;
  }
}

void measureForces(const std::vector<double>& forces, double meanC, std::map<std::string, double>& v,
                   io::Snapshot* snapshot) {
  const double lambda = analysis::exponentialRate(forces);
  v["lambda"] = lambda;
  v["mean_force_over_mg"] = 1.0 / lambda;
  if (!std::isnan(meanC)) v["C_over_lambda"] = meanC / lambda;
  if (snapshot) std::tie(snapshot->histogramEdges, snapshot->histogramDensity) = analysis::histogram(forces, 0.25);
}

void attachView(io::Snapshot& snap, const geometry::GrainShape& shape) {
  analysis::ChildView view = analysis::childView(shape, snap.grains);
  snap.childPositions = std::move(view.positions);
  snap.axes = std::move(view.axes);
}

}  // namespace interlock::runner
