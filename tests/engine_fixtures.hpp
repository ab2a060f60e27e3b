#pragma once
// Small worlds for the engine-level physical tests, shared by every engine.
#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/engine.hpp"
#include "geometry/grain.hpp"

namespace interlock::testing {

using engine::GrainState;
using engine::Vec3;
using engine::WorldSpec;

inline constexpr double kDiameter = 0.01;  // 1 cm (docs/physics.md, Units)

inline WorldSpec emptyWorld(double sphericity) {
  WorldSpec w;
  w.shape = geometry::makeGrainFromSphericity(sphericity, kDiameter);
  return w;
}

inline double mass(const WorldSpec& w) { return w.density * w.shape.volume; }

/// Kinetic energy (translation + rotation) of all grains (unit: J).
inline double kineticEnergy(const engine::Engine& e, const WorldSpec& w) {
  double energy = 0.0;
  const double m = mass(w);
  for (std::size_t i = 0; i < e.grainCount(); ++i) {
    const GrainState s = e.grain(i);
    const Eigen::Matrix3d r = s.orientation.toRotationMatrix();
    const Eigen::Matrix3d inertia = r * (w.shape.inertiaOverMass * m) * r.transpose();
    energy += 0.5 * m * s.velocity.squaredNorm() + 0.5 * s.angularVelocity.dot(inertia * s.angularVelocity);
  }
  return energy;
}

/// Total angular momentum about the origin (unit: kg m²/s).
inline Vec3 angularMomentum(const engine::Engine& e, const WorldSpec& w) {
  Vec3 total = Vec3::Zero();
  const double m = mass(w);
  for (std::size_t i = 0; i < e.grainCount(); ++i) {
    const GrainState s = e.grain(i);
    const Eigen::Matrix3d r = s.orientation.toRotationMatrix();
    total += m * s.position.cross(s.velocity) + r * (w.shape.inertiaOverMass * m) * r.transpose() * s.angularVelocity;
  }
  return total;
}

inline Vec3 linearMomentum(const engine::Engine& e, const WorldSpec& w) {
  Vec3 total = Vec3::Zero();
  for (std::size_t i = 0; i < e.grainCount(); ++i) total += mass(w) * e.grain(i).velocity;
  return total;
}

/// Sum of overlaps of all contacts at the current positions (unit: m).
inline double totalOverlap(engine::Engine& e) {
  double sum = 0.0;
  e.refreshContacts();
  e.forEachContact([&](const engine::ContactRecord& c) { sum += c.overlap; });
  return sum;
}

/// Result of one binary collision, measured from the trajectory.
struct CollisionResult {
  double contactTime = 0.0;     // from interpolated zero crossings of the overlap (unit: s)
  Vec3 velocityOut = Vec3::Zero();
  Vec3 angularVelocityOut = Vec3::Zero();
  double normalImpulseIntegral = 0.0;  // ∫ |F_n| dt over the contact (unit: N s)
};

/// Step until the contact measured by `signedOverlap` (positive while touching, computed from
/// the grains' states) has begun and ended, then `after` further steps. Crossing times are
/// interpolated linearly between steps, so the contact time is not quantised to dt.
inline CollisionResult collide(engine::Engine& e, double dt, int grain,
                               const std::function<double(const engine::Engine&)>& signedOverlap,
                               int maxSteps = 1000000, int after = 5) {
  CollisionResult result;
  bool started = false, ended = false;
  double previous = signedOverlap(e);
  double tStart = 0.0, tEnd = 0.0;
  int afterLeft = after;
  for (int s = 0; s < maxSteps && afterLeft > 0; ++s) {
    const double t0 = e.time();
    e.step(dt);
    const double overlap = signedOverlap(e);
    if (!started && overlap > 0.0) {
      started = true;
      tStart = t0 + dt * (-previous) / (overlap - previous);
    }
    if (started && !ended) {
      e.refreshContacts();
      e.forEachContact([&](const engine::ContactRecord& c) { result.normalImpulseIntegral += std::abs(c.normalForce) * dt; });
      if (overlap <= 0.0) {
        ended = true;
        tEnd = t0 + dt * previous / (previous - overlap);
      }
    }
    if (ended) --afterLeft;
    previous = overlap;
  }
  result.contactTime = ended ? tEnd - tStart : -1.0;
  result.velocityOut = e.grain(static_cast<std::size_t>(grain)).velocity;
  result.angularVelocityOut = e.grain(static_cast<std::size_t>(grain)).angularVelocity;
  return result;
}

}  // namespace interlock::testing
