#include "protocol/pour.hpp"

#include <algorithm>
#include <cmath>

namespace interlock::protocol {

std::vector<int> slabsOf(const std::vector<engine::GrainState>& column, double batchHeight) {
  std::vector<int> slab(column.size(), 0);
  if (column.empty()) return slab;
  double bottom = column.front().position.z();
  for (const auto& g : column) bottom = std::min(bottom, g.position.z());
  for (std::size_t i = 0; i < column.size(); ++i)
    slab[i] = static_cast<int>(std::floor((column[i].position.z() - bottom) / batchHeight));
  return slab;
}

PourResult pourInBatches(const RunPlan& plan, const EngineMaker& make, const Protocol::StepObserver& observer) {
  const engine::WorldSpec& world = plan.world;
  const scene::FillSection& fill = plan.protocol.fill.value();
  const double bounding = world.shape.boundingRadius;
  const double gap = 2.0 * bounding * fill.clearance;
  const std::vector<int> slab = slabsOf(world.grains, fill.batchHeight);
  const int slabs = slab.empty() ? 0 : *std::max_element(slab.begin(), slab.end()) + 1;
  PourResult result;
  std::vector<engine::GrainState> poured;
  double floorTop = world.container ? world.container->floorZ : 0.0;
  for (int b = 0; b < slabs; ++b) {
    std::vector<engine::GrainState> batch;
    for (std::size_t i = 0; i < world.grains.size(); ++i)
      if (slab[i] == b) batch.push_back(world.grains[i]);
    if (batch.empty()) continue;
    // Lower the slab until its lowest bounding sphere is one clearance above the pile's top
    // (never raise it).
    double pileTop = floorTop, slabBottom = batch.front().position.z() - bounding;
    for (const auto& g : poured) pileTop = std::max(pileTop, g.position.z() + bounding);
    for (const auto& g : batch) slabBottom = std::min(slabBottom, g.position.z() - bounding);
    const double shift = std::min(0.0, pileTop + gap - slabBottom);
    for (auto& g : batch) g.position.z() += shift;
    for (auto& g : poured) g.velocity = g.angularVelocity = engine::Vec3::Zero();
    poured.insert(poured.end(), batch.begin(), batch.end());

    engine::WorldSpec w = world;
    w.grains = poured;
    std::unique_ptr<engine::Engine> e = make(w);
    e->setTime(result.time);
    Protocol p(*e, plan.protocol, w.shape, plan.dt);
    p.setSteps(result.steps);
    p.setStepObserver(observer);
    const RelaxResult relaxed = p.relax();
    ++result.batches;
    if (relaxed.reachedRest) ++result.batchesAtRest;
    result.maxSpeed = std::max(result.maxSpeed, relaxed.maxSpeed);
    result.time = e->time();
    result.steps = p.steps();
    for (std::size_t i = 0; i < poured.size(); ++i) poured[i] = e->grain(i);
  }
  for (auto& g : poured) g.velocity = g.angularVelocity = engine::Vec3::Zero();
  result.grains = std::move(poured);
  return result;
}

}  // namespace interlock::protocol
