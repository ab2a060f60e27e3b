#include "protocol/run_plan.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "analysis/registry.hpp"
#include "contact/contact_law.hpp"
#include "protocol/world_builder.hpp"

namespace interlock::protocol {

RunPlan plan(const scene::Scene& scene, const std::function<void(std::size_t, double)>& placementProgress) {
  RunPlan p;
  p.world = buildWorld(scene, placementProgress);
  p.dt = timeStep(scene, p.world);
  p.engine = scene.run.engine;
  p.effects = scene.effects();
  const engine::WorldSpec& w = p.world;

  // The contact's constants, as the engines derive them (one grain's mobility, the step's laws).
  p.mass = w.density * w.shape.volume;
  p.smallestEffectiveMass = engine::smallestPairMass(w);
  p.contactTime = engine::criticalContactTime(w);
  p.contactTimeCentral = contact::contactTime(0.5 * p.mass, w.law);
  p.gammaContinuum = contact::normalDamping(0.5 * p.mass, w.law);
  p.gammaWallContinuum = contact::normalDamping(p.mass, w.law);
  const double smallestMoment =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(w.shape.inertiaOverMass * p.mass).eigenvalues().minCoeff();
  const contact::BodyMobility mobility =
      contact::bodyMobility(p.mass, smallestMoment, w.shape.maxChildOffset, w.shape.boundingRadius, w.law);
  contact::StepLaws laws(p.mass, mobility.normal, w.law);
  laws.prepare(p.dt);
  p.gammaStep = laws.grain().damping.gamma;

  // g: the scene's, or standard gravity as the unit of weight (forces over m g, the tap's A).
  p.gravity = scene.gravity ? scene.gravity->acceleration : scene::kStandardGravity;

  ProtocolSettings& s = p.protocol;
  if (scene.tapping) {
    TapSettings t;
    t.taps = scene.tapping->taps;
    t.gamma = scene.tapping->gamma;
    t.omega = 2.0 * M_PI * scene.tapping->frequency;
    t.amplitude = t.gamma * p.gravity / (t.omega * t.omega);
    t.period = 2.0 * M_PI / t.omega;
    t.stepsPerTap = std::lround(t.period / p.dt);
    s.tapping = t;
  }
  s.relax = scene.relax;
  s.smallestChildRadius = *std::min_element(w.shape.childRadii.begin(), w.shape.childRadii.end());
  s.maxOverlap = scene.integration.maxOverlap * s.smallestChildRadius;
  s.duration = scene.run.duration;
  s.fill = scene.fill;

  ObservableSet& o = p.observables;
  o.names = scene.output.observables;
  for (const std::string& name : o.names)
    o.contacts = o.contacts || (analysis::findObservable(name)->needs & (analysis::kNeedsContacts | analysis::kNeedsForces));
  return p;
}

}  // namespace interlock::protocol
