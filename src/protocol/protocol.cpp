#include "protocol/protocol.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace interlock::protocol {

KineticState kineticState(const engine::Engine& engine, const geometry::GrainShape& shape, double energyBelowSpeed) {
  KineticState k;
  const double m = engine.grainMass();
  // Every step of a relaxation reads the whole pile: the engine's copy (Engine::grains).
  const std::vector<engine::GrainState>& states = engine.grains();
  const std::size_t n = states.size();
  for (std::size_t i = 0; i < n; ++i) {
    const engine::GrainState& s = states[i];
    if (!std::isfinite(s.velocity.squaredNorm() + s.angularVelocity.squaredNorm()) || !s.position.allFinite()) {
      std::ostringstream os;
      os << "numerical instability at t = " << engine.time() << " s: grain " << i
         << " has a non-finite state (position " << s.position.transpose() << ", velocity " << s.velocity.transpose()
         << "); the time step is probably too large for the stiffness";
      throw InstabilityError(os.str());
    }
    k.maxSpeed = std::max(k.maxSpeed, s.velocity.norm() + s.angularVelocity.norm() * shape.boundingRadius);
  }
  if (!(k.maxSpeed < energyBelowSpeed)) {
    k.energyPerGrain = std::numeric_limits<double>::infinity();
    return k;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const engine::GrainState& s = states[i];
    // ½ ω·I_world ω as ½ m ω_b·(I/m) ω_b in the body frame (ω_b = q⁻¹ ω): no world tensor per
    // grain.
    const engine::Vec3 wb = s.orientation.conjugate() * s.angularVelocity;
    k.energyPerGrain += 0.5 * m * s.velocity.squaredNorm() + 0.5 * m * wb.dot(shape.inertiaOverMass * wb);
  }
  if (n > 0) k.energyPerGrain /= static_cast<double>(n);
  return k;
}

Protocol::Protocol(engine::Engine& engine, const ProtocolSettings& settings, const geometry::GrainShape& shape, double dt)
    : engine_(engine), settings_(settings), shape_(shape), dt_(dt) {}

void Protocol::guard(bool checkFinite) {
  const engine::DeepestContact d = engine_.deepestContact();
  if (d.overlap > settings_.maxOverlap || !std::isfinite(d.overlap)) {
    std::ostringstream os;
    os << "numerical instability at step " << steps_ << " (t = " << engine_.time() << " s): the contact of grain "
       << d.grainA << " child " << d.childA << " with " << (d.grainB >= 0 ? "grain " + std::to_string(d.grainB) + " child " + std::to_string(d.childB) : std::string("a wall"))
       << " overlaps by " << d.overlap << " m, beyond [integration] max_overlap = " << settings_.maxOverlap
       << " m; the time step is too large for the stiffness, or the scene drives grains into each other";
    throw InstabilityError(os.str());
  }
  if (checkFinite) kineticState(engine_, shape_);  // throws on a non-finite state
  if (steps_ % 1000 == 0 || lastGood_.empty()) {  // sampled from the first step on
    lastGood_.resize(engine_.grainCount());
    for (std::size_t i = 0; i < lastGood_.size(); ++i) lastGood_[i] = engine_.grain(i);
    lastGoodTime_ = engine_.time();
  }
}

void Protocol::advance() {
  engine_.step(dt_);
  ++steps_;
  guard(steps_ % 64 == 0);
  if (observer_) observer_(engine_, steps_);
}

long Protocol::resolveInitialOverlaps() {
  // Quench down to 1e-4 of the smallest radius: the elastic energy left, ½ k δ², then gives
  // speeds of a few mm/s at most.
  const double smallest = settings_.smallestChildRadius;
  if (!(engine_.deepestContact().overlap > 0.05 * smallest)) {
    engine_.refreshContacts();
    if (!(engine_.deepestContact().overlap > 0.05 * smallest)) return 0;
  }
  const double target = 1e-4 * smallest;
  long quenched = 0;
  while (engine_.deepestContact().overlap > target && quenched < 100000) {
    engine_.step(dt_);
    ++quenched;
    std::vector<engine::GrainState> grains(engine_.grainCount());
    for (std::size_t i = 0; i < grains.size(); ++i) {
      grains[i] = engine_.grain(i);
      grains[i].velocity.setZero();
      grains[i].angularVelocity.setZero();
    }
    engine_.setGrains(grains);
    engine_.refreshContacts();
  }
  return quenched;
}

RelaxResult Protocol::relax() { return relaxFrom(RelaxCursor{engine_.time(), -1.0}, {}); }

RelaxResult Protocol::relaxFrom(RelaxCursor cursor, const std::function<void(const RelaxCursor&)>& checkpoint) {
  const scene::RelaxSection& r = settings_.relax;
  RelaxResult result;
  result.maxSpeed = cursor.maxSpeed;
  // The criterion is checked on every step so that the rest state does not depend on a
  // sampling interval.
  for (long n = 1; engine_.time() - cursor.start < r.maxTime; ++n) {
    advance();
    const KineticState k = kineticState(engine_, shape_, r.maxSpeed);  // also the finite-state guard
    result.maxSpeed = cursor.maxSpeed = std::max(result.maxSpeed, k.maxSpeed);
    const bool still = k.energyPerGrain < r.kineticEnergy && k.maxSpeed < r.maxSpeed;
    if (!still) {
      cursor.restSince = -1.0;
    } else {
      if (cursor.restSince < 0.0) cursor.restSince = engine_.time();
      if (engine_.time() - cursor.restSince >= r.minDuration) {
        result.reachedRest = true;
        break;
      }
    }
    if (checkpoint && (n & 1023) == 0) checkpoint(cursor);
  }
  result.duration = engine_.time() - cursor.start;
  return result;
}

RelaxResult Protocol::tap() {
  if (!settings_.tapping) throw std::logic_error("tap() without a [tapping] section");
  const double t0 = engine_.time();
  const double period = settings_.tapping->period;
  const long tapSteps = std::lround(period / dt_);  // the plan's stepsPerTap, for this protocol's dt
  const double a = settings_.tapping->amplitude, w = settings_.tapping->omega;
  engine_.setContainerDrive([t0, a, w, period](double t) {
    const double phase = t - t0;
    if (phase <= 0.0 || phase >= period) return engine::ContainerPose{0.0, 0.0};
    return engine::ContainerPose{a * std::sin(w * phase), a * w * std::cos(w * phase)};
  });
  for (long s = 0; s < tapSteps; ++s) advance();
  // The container stops dead after one period (the paper's protocol) and the driver is removed.
  engine_.setContainerDrive({});
  return relax();
}

void Protocol::runFor(double duration) {
  const long n = std::lround(duration / dt_);
  for (long s = 0; s < n; ++s) advance();
}

}  // namespace interlock::protocol
