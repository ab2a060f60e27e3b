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

double smallestPairMass(const WorldSpec& spec) {
  const double mass = spec.density * spec.shape.volume;
  const double smallestMoment =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(spec.shape.inertiaOverMass * mass).eigenvalues().minCoeff();
  return contact::smallestEffectiveMass(mass, smallestMoment, spec.shape.maxChildOffset, /*wall=*/false);
}

double criticalContactTime(const WorldSpec& spec) { return contact::contactTime(smallestPairMass(spec), spec.law); }

double stableTimeStep(const WorldSpec& spec, double fraction) {
  if (!(fraction > 0.0)) throw std::invalid_argument("time-step fraction n of dt = t_c/n must be positive");
  return criticalContactTime(spec) / fraction;
}

}  // namespace interlock::engine
