#include "contact/contact_law.hpp"

#include "contact/models.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace interlock::contact {

double normalDamping(double effectiveMass, const ContactLawSettings& s) {
  const double lnE = std::log(s.restitution);
  return -2.0 * lnE * std::sqrt(effectiveMass * s.normalStiffness) / std::sqrt(lnE * lnE + M_PI * M_PI);
}

double contactTime(double effectiveMass, const ContactLawSettings& s) {
  const double lnE = std::log(s.restitution);
  return std::sqrt(effectiveMass / s.normalStiffness) * std::sqrt(lnE * lnE + M_PI * M_PI);
}

double centralCollisionRestitution(const PairLaw& law, double effectiveMass, double networkMobility, double dt) {
  // The relative coordinate of the pair: overlap δ, its rate r = dδ/dt (approach at 1 m/s;
  // the law is linear, so the result does not depend on the speed). One step is the DEM's
  // kick-drift-kick; Bullet's symplectic Euler with the same extrapolation is the same map.
  constexpr int kPhases = 4;
  double sum = 0.0;
  for (int phase = 0; phase < kPhases; ++phase) {
    const double approach = 1.0;
    double overlap = -(0.5 + static_cast<double>(phase) / kPhases) * approach * dt;
    double rate = approach, acceleration = 0.0, damping = 0.0;
    // Ten undamped half periods: far longer than any damped contact.
    const int maxSteps = 100 + static_cast<int>(10.0 * M_PI * std::sqrt(effectiveMass / law.normal.stiffness) / dt);
    for (int step = 0; step < maxSteps; ++step) {
      rate += 0.5 * dt * acceleration;
      overlap += rate * dt;
      const double predicted = rate + 0.5 * dt * acceleration;
      const NormalContact contact = normalForce(law, overlap, -predicted, dt, damping, networkMobility);
      damping = contact.damping;
      acceleration = -contact.force / effectiveMass;
      rate += 0.5 * dt * acceleration;
      if (rate < 0.0 && overlap < -windowReach(std::abs(rate), dt)) break;  // apart, beyond the window
    }
    sum += -rate / approach;
  }
  return sum / kPhases;
}

PairLaw makePairLaw(double effectiveMass, const ContactLawSettings& s, double dt, double networkMobility, bool wall) {
  if (!(effectiveMass > 0.0)) throw std::invalid_argument("contact law: effective mass must be positive");
  const ChosenModels models = chosenModels(s);
  PairLaw law;
  law.normal = {s.normalStiffness, s.clampAttractiveNormalForce};
  const bool dashpot = models.damping->historySize > 0;
  law.damping.gamma = dashpot ? normalDamping(effectiveMass, s) : 0.0;
  // The history's layout comes from the scene's models, the same for walls without friction.
  const int tangentialHistory = models.tangential ? models.tangential->historySize : 0;
  law.dampingSlot = dashpot ? tangentialHistory : -1;
  law.historySize = tangentialHistory + models.damping->historySize;
  if (models.tangential && !(wall && !s.frictionalWalls)) {
    law.tangential.kernel = models.tangential->kernel;
    law.tangential.friction = s.friction;
    law.tangential.damping = models.tangential->kernel == &springTangentialKernel ? s.springDamping : s.tangentialDamping;
    law.tangential.stiffness = s.springStiffness;
  }
  if (!dashpot) return law;
  if (!(dt > 0.0) || !s.dampingForStep || law.normal.clampAttractive || !(s.restitution < 1.0)) return law;  // ε = 1: γ_n = 0 exactly
  // Bisection: the restitution falls monotonically with γ_n.
  double& gamma = law.damping.gamma;
  double low = 0.5 * gamma, high = 1.5 * gamma;
  for (int i = 0; i < 50; ++i) {
    gamma = 0.5 * (low + high);
    (centralCollisionRestitution(law, effectiveMass, networkMobility, dt) > s.restitution ? low : high) = gamma;
  }
  gamma = 0.5 * (low + high);
  return law;
}

Eigen::Vector3d noTangentialForce(const TangentialModel&, const TangentialInput&, const double*, double*) {
  return Eigen::Vector3d::Zero();
}

// evaluate() calls tangentialForce inline for this model; this is the same kernel through the
// table's pointer (for a caller without evaluate's shortcut).
Eigen::Vector3d viscousTangentialForce(const TangentialModel& law, const TangentialInput& c, const double* previous,
                                       double* next) {
  const Eigen::Vector3d f = tangentialForce(law, c.normalForce, c.relativeVelocity, c.normal,
                                            Eigen::Map<const Eigen::Vector3d>(previous), c.networkMobility, c.dt,
                                            c.fraction);
  Eigen::Map<Eigen::Vector3d> out(next);
  out = f;
  return f;
}

Eigen::Vector3d springTangentialKernel(const TangentialModel& law, const TangentialInput& c, const double* previous,
                                       double* next) {
  Eigen::Vector3d displacement;
  const Eigen::Vector3d f = springTangentialForce(law, c, Eigen::Map<const Eigen::Vector3d>(previous), displacement);
  Eigen::Map<Eigen::Vector3d> out(next);
  out = displacement;
  return f;
}

double smallestEffectiveMass(double mass, double smallestPrincipalInertia, double maxChildOffset, bool wall) {
  const double perBody = 1.0 / mass + maxChildOffset * maxChildOffset / smallestPrincipalInertia;
  return 1.0 / (wall ? perBody : 2.0 * perBody);
}

}  // namespace interlock::contact

namespace interlock::contact {

StepLaws::StepLaws(double grainMass, double normalMobility, const ContactLawSettings& settings)
    : grainMass_(grainMass), normalMobility_(normalMobility), settings_(settings) {
  grain_ = makePairLaw(0.5 * grainMass_, settings_);
  wall_ = makePairLaw(grainMass_, settings_, 0.0, 0.0, /*wall=*/true);
}

void StepLaws::prepare(double dt) {
  if (dt == dt_) return;
  dt_ = dt;
  grain_ = makePairLaw(0.5 * grainMass_, settings_, dt, 2.0 * normalMobility_);
  wall_ = makePairLaw(grainMass_, settings_, dt, normalMobility_, /*wall=*/true);
}

}  // namespace interlock::contact
