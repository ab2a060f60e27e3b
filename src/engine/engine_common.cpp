#include <Eigen/Eigenvalues>
#include <stdexcept>

#include "engine/engine.hpp"

namespace interlock::engine {

PrincipalFrame principalFrame(const geometry::GrainShape& shape, double mass) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(shape.inertiaOverMass * mass);
  PrincipalFrame frame;
  frame.axes = eig.eigenvectors();
  if (frame.axes.determinant() < 0) frame.axes.col(2) *= -1.0;
  frame.moments = eig.eigenvalues();
  return frame;
}

Quat rotateFreely(const Quat& q0, const Vec3& angularMomentum, const Vec3& principalMoments, bool isotropic, double dt) {
  if (isotropic) {
    // ω = L/I is constant and the free rotor is an exact rotation about it.
    const Vec3 omega = angularMomentum * (3.0 / principalMoments.sum());
    const double angle = omega.norm() * dt;
    return angle > 0.0 ? (Quat(Eigen::AngleAxisd(angle, omega / omega.norm())) * q0).normalized() : q0;
  }
  Quat q = q0;
  Vec3 lb = q.conjugate() * angularMomentum;
  static constexpr int kAxis[5] = {0, 1, 2, 1, 0};
  static constexpr double kShare[5] = {0.5, 0.5, 1.0, 0.5, 0.5};
  for (int s = 0; s < 5; ++s) {
    const int k = kAxis[s];
    const double angle = kShare[s] * dt * lb[k] / principalMoments[k];
    if (angle == 0.0) continue;
    const Eigen::AngleAxisd rotation(angle, Vec3::Unit(k));
    q = q * Quat(rotation);
    lb = rotation.inverse() * lb;
  }
  return q.normalized();
}

double smallestPairMass(const WorldSpec& spec) {
  const double mass = spec.density * spec.shape.volume;
  const double smallestMoment =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(spec.shape.inertiaOverMass * mass).eigenvalues().minCoeff();
  return contact::smallestEffectiveMass(mass, smallestMoment, spec.shape.maxChildOffset, /*wall=*/false);
}

double criticalContactTime(const WorldSpec& spec) { return contact::contactTime(smallestPairMass(spec), spec.law); }

contact::ContactMasses contactMasses(const WorldSpec& spec) {
  const double mass = spec.density * spec.shape.volume;
  const double smallestMoment =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(spec.shape.inertiaOverMass * mass).eigenvalues().minCoeff();
  // In the tangent plane the lever arm reaches the bounding radius (contact::BodyMobility).
  const double tangentialPerBody = 1.0 / mass + spec.shape.boundingRadius * spec.shape.boundingRadius / smallestMoment;
  return {smallestPairMass(spec), 1.0 / (2.0 * tangentialPerBody)};
}

double stepTimeScale(const WorldSpec& spec) { return contact::stepLimit(spec.law, contactMasses(spec)).timeScale; }

double stableTimeStep(const WorldSpec& spec, double fraction) {
  if (!(fraction > 0.0)) throw std::invalid_argument("time-step fraction n of dt = t/n must be positive");
  return stepTimeScale(spec) / fraction;
}

}  // namespace interlock::engine
