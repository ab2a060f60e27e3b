#pragma once
// The paper's contact law (Ludewig & Vandewalle 2012, eqs. 1-3), shared by both engines.
//
// Sign convention: the overlap δ = (r_a + r_b) - |c_a - c_b| is POSITIVE when the spheres
// interpenetrate (the paper writes δ = d - 2R, negative on overlap; we flip it so that the
// spring term reads k_n δ). The unit normal n points from B to A, so a positive normal force
// F_n pushes A along +n and B along -n. The relative velocity is that of A's material point
// minus B's at the contact point, rigid rotation included: v = v_A + ω_A × (p - x_A) - (v_B + ω_B × (p - x_B)).
//
//   normal (eqs. 1-2):    F_n = k_n δ + γ_n dδ/dt,  dδ/dt = -v·n
//   tangential (eq. 3):   F_t = -k_t v_t,  v_t = v - (v·n) n,  |F_t| <= μ |F_n|
//
// The force on A is F_n n + F_t; on B its opposite; both act at the contact point.
// By default F_n may become negative (attractive) near the end of a contact: that is the
// plain linear spring-dashpot, whose restitution is exactly ε when the contact ends at
// δ = 0 (NOTES §3). `clampAttractiveNormalForce` clamps F_n at zero instead.
//
// These are pure functions: no world access, so both engines call exactly this code.

#include <Eigen/Core>
#include <cmath>

namespace interlock::contact {

/// Scene-level settings of the law. Defaults: the paper's values (k_n, ε, μ) and NOTES §3.
struct ContactLawSettings {
  /// Normal stiffness k_n (unit: N/m). Paper: 1e6.
  double normalStiffness = 1e6;
  /// Normal restitution ε of a central binary collision, grain-grain and grain-wall (dimensionless). Paper: 0.25.
  double restitution = 0.25;
  /// Coulomb bound μ of |F_t| / |F_n| (dimensionless). Paper: 0.4.
  double friction = 0.4;
  /// Tangential viscous constant k_t of F_t = -k_t v_t (unit: N s/m). The paper calls it
  /// "a purely numerical constant" and gives no value. Default 20 N s/m: about the normal
  /// damping γ_n of a central grain-grain contact at the paper's k_n, ε and a 1 cm glass
  /// grain (γ_n = 20.6 N s/m), so tangential and normal relative motion are damped on the
  /// same time scale. It must satisfy k_t dt << m_eff (explicit stability): at dt = t_c/20
  /// the product is about 1e-4 kg, against m_eff of order 1e-4..1e-3 kg.
  double tangentialDamping = 20.0;
  /// Clamp F_n at zero (no attractive dashpot force at the end of a contact).
  bool clampAttractiveNormalForce = false;
};

/// The constants of the law for one kind of pair (grain-grain or grain-wall).
struct PairLaw {
  double stiffness = 0.0;          ///< k_n (unit: N/m)
  double damping = 0.0;            ///< γ_n (unit: N s/m)
  double friction = 0.0;           ///< μ (dimensionless)
  double tangentialDamping = 0.0;  ///< k_t (unit: N s/m)
  bool clampAttractive = false;
};

/// γ_n = -2 ln(ε) sqrt(m_eff k_n) / sqrt(ln²ε + π²): the damping for which a linear
/// spring-dashpot of effective mass m_eff (unit: kg) rebounds with restitution ε.
double normalDamping(double effectiveMass, const ContactLawSettings& settings);

/// Duration of a central contact of effective mass m_eff (unit: s):
/// t_c = π / sqrt(k/m - (γ/2m)²) = sqrt(m_eff/k_n) sqrt(ln²ε + π²).
double contactTime(double effectiveMass, const ContactLawSettings& settings);

/// The law for pairs whose translational effective mass is m_eff (unit: kg).
/// Grain-grain: m_eff = m/2 for equal grains; grain-wall: m_eff = m (the wall is immovable).
PairLaw makePairLaw(double effectiveMass, const ContactLawSettings& settings);

/// The smallest effective mass an off-centre contact of two such grains can see (unit: kg):
/// 1/m_eff = 1/m_a + 1/m_b + |r_a × n|²/I_a + |r_b × n|²/I_b, maximised over contact points.
/// For a contact on a child sphere of centre c, |r × n| <= |c|, so the bound uses the
/// largest child offset and the smallest principal moment. `wall` = true: the other body
/// is immovable.
double smallestEffectiveMass(double mass, double smallestPrincipalInertia, double maxChildOffset, bool wall);

/// Scalar normal force F_n (unit: N) from overlap δ (m, > 0) and normal relative velocity
/// v·n (m/s, < 0 while approaching). Eqs. (1)-(2).
inline double normalForce(const PairLaw& law, double overlap, double normalVelocity) {
  const double f = law.stiffness * overlap - law.damping * normalVelocity;
  return law.clampAttractive ? std::max(f, 0.0) : f;
}

/// Tangential force on A (unit: N), eq. (3): viscous, bounded by μ |F_n|.
inline Eigen::Vector3d tangentialForce(const PairLaw& law, double normalForceValue,
                                       const Eigen::Vector3d& relativeVelocity, const Eigen::Vector3d& normal) {
  const Eigen::Vector3d vt = relativeVelocity - relativeVelocity.dot(normal) * normal;
  Eigen::Vector3d ft = -law.tangentialDamping * vt;
  const double bound = law.friction * std::abs(normalForceValue);
  const double magnitude2 = ft.squaredNorm();
  if (magnitude2 > bound * bound) ft *= bound / std::sqrt(magnitude2);
  return ft;
}

}  // namespace interlock::contact
