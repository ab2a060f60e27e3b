#include <Eigen/Eigenvalues>
#include <cmath>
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
    // The rotation by the angle 2x = |ω| dt about ω is the quaternion (cos x, (sin x / x) h),
    // h = ω dt / 2, x = |h|. Between two kicks x is far below 0.03 (|ω| dt < 0.06 rad), where
    // the Taylor series of both to x⁸ leave less than 1e-22 (below the last bit): no square
    // root and no sincos (a DEM step 3-4% cheaper, docs/performance.md). Beyond, sincos.
    const Vec3 half = angularMomentum * (1.5 * dt / principalMoments.sum());
    const double x2 = half.squaredNorm();
    if (!(x2 > 0.0)) return q0;
    double c = 0.0, s = 0.0;  // cos x, sin x / x
    if (x2 < 1e-3) {
      c = 1.0 - x2 * (1.0 / 2.0) * (1.0 - x2 * (1.0 / 12.0) * (1.0 - x2 * (1.0 / 30.0) * (1.0 - x2 * (1.0 / 56.0))));
      s = 1.0 - x2 * (1.0 / 6.0) * (1.0 - x2 * (1.0 / 20.0) * (1.0 - x2 * (1.0 / 42.0) * (1.0 - x2 * (1.0 / 72.0))));
    } else {
      const double x = std::sqrt(x2);
      c = std::cos(x);
      s = std::sin(x) / x;
    }
    // Renormalised by one Newton step for 1/|q| (q0 is a unit quaternion, so |q|² = 1 + ε with ε
    // of the order of the rounding, and the step leaves |q| = 1 to O(ε²)): no root, no division.
    Quat q = Quat(c, s * half.x(), s * half.y(), s * half.z()) * q0;
    q.coeffs() *= 1.5 - 0.5 * q.squaredNorm();
    return q;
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
