#include "contact/contact_law.hpp"

#include <algorithm>
#include <stdexcept>

namespace interlock::contact {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

double normalDamping(double effectiveMass, const ContactLawSettings& s) {
  const double lnE = std::log(s.restitution);
  return -2.0 * lnE * std::sqrt(effectiveMass * s.normalStiffness) / std::sqrt(lnE * lnE + kPi * kPi);
}

double contactTime(double effectiveMass, const ContactLawSettings& s) {
  const double lnE = std::log(s.restitution);
  return std::sqrt(effectiveMass / s.normalStiffness) * std::sqrt(lnE * lnE + kPi * kPi);
}

PairLaw makePairLaw(double effectiveMass, const ContactLawSettings& s) {
  if (!(effectiveMass > 0.0)) throw std::invalid_argument("contact law: effective mass must be positive");
  PairLaw law;
  law.stiffness = s.normalStiffness;
  law.damping = normalDamping(effectiveMass, s);
  law.friction = s.friction;
  law.tangentialDamping = s.tangentialDamping;
  law.clampAttractive = s.clampAttractiveNormalForce;
  return law;
}

double smallestEffectiveMass(double mass, double smallestPrincipalInertia, double maxChildOffset, bool wall) {
  const double perBody = 1.0 / mass + maxChildOffset * maxChildOffset / smallestPrincipalInertia;
  return 1.0 / (wall ? perBody : 2.0 * perBody);
}

}  // namespace interlock::contact
