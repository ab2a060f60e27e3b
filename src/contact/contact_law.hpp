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
// δ = 0 (docs/physics.md, Units). `clampAttractiveNormalForce` clamps F_n at zero instead.
//
// These are pure functions: no world access, so both engines call exactly this code.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>

namespace interlock::contact {

/// Scene-level settings of the law. Defaults: the paper's values (k_n, ε, μ) and docs/physics.md.
/// The three sub-models are chosen by name from the table in contact/models.hpp, which says
/// which of the constants below each one reads.
struct ContactLawSettings {
  /// The normal spring ([contact] normal): "hooke", F = k_n δ (eq. 1).
  std::string normalModel = "hooke";
  /// The normal dashpot ([contact] damping): "restitution", γ_n from ε (eq. 2); "none": γ_n = 0.
  std::string dampingModel = "restitution";
  /// The tangential model ([friction] model): "viscous", eq. (3); "spring", Cundall-Strack.
  /// Without [friction] the tangential model is "none" whatever this says (`tangential`).
  std::string tangentialModel = "viscous";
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
  /// same time scale. Its integration is implicit (tangentialForce), so it sets no limit on dt.
  double tangentialDamping = 20.0;
  /// Stiffness k_s of the tangential spring, F_t = -k_s ξ - γ_t v_t (unit: N/m). Default 2/7 of
  /// the paper's k_n: the ratio at which a sphere's tangential and normal oscillations on a
  /// contact have the same period (Silbert et al. 2001's choice, LAMMPS's documented default).
  double springStiffness = 2.0 / 7.0 * 1e6;
  /// Damping γ_t of the tangential spring (unit: N s/m); explicit, so it enters the spring's
  /// limit on dt (models.hpp). Default 0: the spring alone, the slip dissipating.
  double springDamping = 0.0;
  /// Clamp F_n at zero (no attractive dashpot force at the end of a contact).
  bool clampAttractiveNormalForce = false;
  /// The scene has [friction]: the tangential model is eq. (3); false: "none" (no tangential
  /// force, its kernel never called).
  bool tangential = true;
  /// The walls (cylinder, floor, lid) have the grains' μ and k_t (the paper is silent; its
  /// text shares only ε between grain-grain and grain-wall contacts). false: frictionless
  /// walls (the wall law's tangential model is "none").
  bool frictionalWalls = true;
  /// γ_n for the step actually taken: the damping whose discrete central collision rebounds
  /// with ε (makePairLaw). false: the continuum formula normalDamping at every dt.
  bool dampingForStep = true;
  /// Integrate the normal and tangential dashpots implicitly with the contact's network
  /// mobility (normalForce, tangentialForce). false: the explicit dashpots (the network
  /// mobility taken as zero), kept for the accuracy study's comparison; they make rest an
  /// unstable state of the step at dt = t_c/20 in a pile.
  bool implicitDashpots = true;
};

/// What a contact carries from one step to the next, as its sub-models declare it
/// (models.hpp `historySize`): the tangential model's values first, then the dashpot's. The
/// engines store it opaquely per contact, keyed by child pair, zero for a new contact, and
/// checkpoint `PairLaw::historySize` values of it in this order. The capacity is the largest
/// total the table's models declare (chosenModels checks it).
inline constexpr int kHistoryCapacity = 4;
struct ContactHistory {
  std::array<double, kHistoryCapacity> values{};
};

/// The law for one kind of pair (grain-grain or grain-wall), composed of three sub-models
/// when it is made (makePairLaw): the normal spring, the normal dashpot and the tangential
/// model. A scene without [friction] (or frictionless walls) gets the tangential model
/// "none", so that no contact tests which effects the scene has.
struct NormalSpring {
  double stiffness = 0.0;        ///< k_n (unit: N/m)
  bool clampAttractive = false;  ///< F_n >= 0
};
struct NormalDashpot {
  double gamma = 0.0;  ///< γ_n (unit: N s/m)
};
struct TangentialModel;
/// What a tangential kernel sees of one contact.
struct TangentialInput {
  double normalForce = 0.0;                                    ///< F_n (unit: N)
  Eigen::Vector3d relativeVelocity = Eigen::Vector3d::Zero();  ///< A's material point over B's (unit: m/s)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();           ///< from B to A
  double networkMobility = 0.0;                                ///< D (unit: 1/kg)
  double dt = 0.0;                                             ///< the step (unit: s)
  double fraction = 0.0;                                       ///< in-contact share of the window (normalForce)
};
/// A tangential kernel: F_t on A (unit: N) from the contact, its history as the model declared
/// it (`previous`, zero for a new contact) and where to write the next step's (`next`).
using TangentialKernel = Eigen::Vector3d (*)(const TangentialModel&, const TangentialInput&, const double* previous,
                                             double* next);
/// No tangential force: the model of a scene without [friction] and of frictionless walls.
Eigen::Vector3d noTangentialForce(const TangentialModel&, const TangentialInput&, const double*, double*);
/// Eq. (3), the paper's: `tangentialForce` with the previous F_t as its history (3 values).
Eigen::Vector3d viscousTangentialForce(const TangentialModel&, const TangentialInput&, const double* previous,
                                       double* next);
/// The Cundall-Strack spring with Coulomb slip (springTangentialForce): the elastic
/// displacement ξ as its history (3 values).
Eigen::Vector3d springTangentialKernel(const TangentialModel&, const TangentialInput&, const double* previous,
                                       double* next);
struct TangentialModel {
  TangentialKernel kernel = &noTangentialForce;
  double friction = 0.0;   ///< μ (dimensionless)
  double damping = 0.0;    ///< k_t of eq. (3), or γ_t of the spring (unit: N s/m)
  double stiffness = 0.0;  ///< k_s of the spring (unit: N/m)
  bool none() const { return kernel == &noTangentialForce; }
};
struct PairLaw {
  NormalSpring normal;
  NormalDashpot damping;
  TangentialModel tangential;
  /// Where the sub-models' history lies in a ContactHistory: the tangential model's values
  /// from 0, the dashpot's at `dampingSlot` (-1: none), `historySize` in all. The same for the
  /// grain-grain and grain-wall laws of a scene (frictionless walls leave their share zero).
  int dampingSlot = -1;
  int historySize = 0;
};

/// γ_n = -2 ln(ε) sqrt(m_eff k_n) / sqrt(ln²ε + π²): the damping for which a linear
/// spring-dashpot of effective mass m_eff (unit: kg) rebounds with restitution ε.
double normalDamping(double effectiveMass, const ContactLawSettings& settings);

/// Duration of a central contact of effective mass m_eff (unit: s):
/// t_c = π / sqrt(k/m - (γ/2m)²) = sqrt(m_eff/k_n) sqrt(ln²ε + π²).
double contactTime(double effectiveMass, const ContactLawSettings& settings);

/// The law for pairs whose translational effective mass is m_eff (unit: kg).
/// Grain-grain: m_eff = m/2 for equal grains; grain-wall: m_eff = m (the wall is immovable).
///
/// With a step dt > 0, γ_n is the damping for which the engines' discrete step (leapfrog, the
/// dashpot's velocity extrapolated half a step, the force averaged over the impulse window:
/// `centralCollisionRestitution`) gives a central collision of that mass the restitution ε,
/// instead of the continuum formula `normalDamping`. Why: the paper defines γ_n as the function
/// of k_n and ε that yields ε; the continuum formula, stepped at dt = t_c/20, yields a
/// restitution 2.2% below ε (the error falls as dt², so the correction vanishes as dt -> 0:
/// γ_n changes by 1.6% at t_c/20). With `clampAttractiveNormalForce` the continuum formula
/// is kept (its restitution is not ε in the continuum either).
/// `wall`: the grain-wall law, whose tangential model is "none" with frictionless walls.
PairLaw makePairLaw(double effectiveMass, const ContactLawSettings& settings, double dt = 0.0,
                    double networkMobility = 0.0, bool wall = false);

/// The grain-grain (m_eff = m/2) and grain-wall (m_eff = m) laws of one grain mass, for the
/// step the engine takes: rebuilt only when dt changes (dt = 0: the continuum γ_n).
/// `normalMobility`: BodyMobility::normal of one grain (1/kg); an isolated pair's network
/// mobility is twice it, an isolated wall contact's once.
class StepLaws {
 public:
  StepLaws() = default;
  StepLaws(double grainMass, double normalMobility, const ContactLawSettings& settings);
  /// Make the laws those of step dt (unit: s); cheap when dt is unchanged.
  void prepare(double dt);
  const PairLaw& grain() const { return grain_; }
  const PairLaw& wall() const { return wall_; }

 private:
  double grainMass_ = 0.0, normalMobility_ = 0.0;
  ContactLawSettings settings_;
  double dt_ = 0.0;
  PairLaw grain_, wall_;
};

/// The restitution of a central collision of effective mass m_eff (kg) under `law`, stepped
/// at dt (s) exactly as the engines step it (the dashpot's network mobility D, 1/kg, that of
/// an isolated pair), averaged over four phases of the onset within a step (the windowed force
/// makes it nearly independent of the phase).
double centralCollisionRestitution(const PairLaw& law, double effectiveMass, double networkMobility, double dt);

/// The smallest effective mass an off-centre contact of two such grains can see (unit: kg):
/// 1/m_eff = 1/m_a + 1/m_b + |r_a × n|²/I_a + |r_b × n|²/I_b, maximised over contact points.
/// For a contact on a child sphere of centre c, |r × n| <= |c|, so the bound uses the
/// largest child offset and the smallest principal moment. `wall` = true: the other body
/// is immovable.
double smallestEffectiveMass(double mass, double smallestPrincipalInertia, double maxChildOffset, bool wall);

/// What one contact exerts over one step, averaged over the step's impulse window.
struct NormalContact {
  double force = 0.0;     ///< F_n averaged over the window (unit: N), on A along n
  double damping = 0.0;   ///< its dashpot part (unit: N): the history of the next step
  double fraction = 0.0;  ///< the share of the window during which the spheres overlap (0..1)
};

/// Normal force F_n (unit: N), eqs. (1)-(2), averaged over the impulse window of a step, its
/// dashpot integrated implicitly.
///
/// Why a window: both engines take a leapfrog step, in which the force evaluated at the
/// positions of time t is the impulse of the whole interval [t - dt/2, t + dt/2]. A contact
/// that begins or ends inside that interval then receives a full step's spring-dashpot force
/// or none: an error of up to γ_n |v_n| dt/2 in the impulse, first order in dt and set by the
/// phase of the onset within the step (the restitution of a head-on collision swung by 5% at
/// dt = t_c/20 between whole and half-integer step counts). Here the overlap is taken as
/// linear in time across the window, δ(s) = δ + (dδ/dt) s, and the piecewise law (zero while
/// apart) is averaged over it exactly: inside the contact the average is the law itself,
/// across the onset or the end it is the in-contact fraction f of the window times the law at
/// the mean overlap of that part. The pair must therefore be evaluated as soon as the window
/// reaches it, i.e. while δ > -|dδ/dt| dt/2 (both engines search that far).
///
/// The dashpot f γ_n dδ/dt is taken implicitly in the same way as the tangential force (see
/// tangentialForce for the derivation and the stability bound), from this contact's previous
/// dashpot force `previousDamping` (0 for a new contact) and its network mobility D: in a pile
/// the explicit dashpots of all a grain's contacts act together, and at dt = t_c/10 they made
/// rest an unstable state of the step. The spring stays explicit (leapfrog).
///
/// `overlap` δ (m, > 0 when the spheres interpenetrate), `normalVelocity` v·n (m/s, < 0 while
/// approaching; dδ/dt = -v·n), `dt` the step (s), `networkMobility` D (1/kg). dt = 0 gives the
/// instantaneous law.
inline NormalContact normalForce(const PairLaw& law, double overlap, double normalVelocity, double dt,
                                 double previousDamping = 0.0, double networkMobility = 0.0) {
  const double rate = -normalVelocity;              // dδ/dt
  const double half = 0.5 * std::abs(rate) * dt;    // |change of δ| over half the window
  NormalContact out;
  double spring = 0.0;
  if (overlap - half >= 0.0) {                      // in contact over the whole window
    out.fraction = 1.0;
    spring = law.normal.stiffness * overlap;
  } else if (overlap + half > 0.0) {                // the onset or the end falls in the window
    const double deepest = overlap + half;          // the overlap at the window's deeper end
    out.fraction = deepest / (2.0 * half);
    spring = out.fraction * law.normal.stiffness * 0.5 * deepest;
  } else {
    return out;
  }
  const double damping = out.fraction * law.damping.gamma;
  const double y = 0.5 * damping * networkMobility * dt;
  out.damping = (y * previousDamping + damping * rate) / (1.0 + y);
  out.force = spring + out.damping;
  if (law.normal.clampAttractive) out.force = std::max(out.force, 0.0);
  return out;
}

/// How far apart (unit: m) two surfaces closing at `closingSpeed` (m/s) can be and still meet
/// the impulse window of a step dt: the search reach of normalForce's window.
inline double windowReach(double closingSpeed, double dt) { return 0.5 * closingSpeed * dt; }

/// The relative-velocity response of a contact point to a unit force at another contact point
/// of the same body, bounded over the body's contact points (unit: 1/kg): 1/m + ρ²/I_min with
/// ρ the lever arm. Along a normal, which passes through a child sphere's centre, the arm is at
/// most the largest child offset d_max (the sphere's 1/m exactly); in the tangent plane at most
/// the bounding radius.
struct BodyMobility {
  double normal = 0.0;      ///< 1/m + d_max²/I_min (unit: 1/kg)
  double tangential = 0.0;  ///< 1/m + ρ_bound²/I_min (unit: 1/kg)
};
/// Zero with `settings.implicitDashpots` off: the dashpots are then explicit.
inline BodyMobility bodyMobility(double mass, double smallestPrincipalInertia, double maxChildOffset,
                                 double boundingRadius, const ContactLawSettings& settings) {
  if (!settings.implicitDashpots) return {};
  return {1.0 / mass + maxChildOffset * maxChildOffset / smallestPrincipalInertia,
          1.0 / mass + boundingRadius * boundingRadius / smallestPrincipalInertia};
}

/// Tangential force on A (unit: N), eq. (3): viscous, bounded by μ |F_n|, integrated
/// implicitly so that no tangential dashpot, alone or in a network, can drive the step unstable.
///
/// Why: the explicit F_t = -k_t v_t is stable only while k_t dt times the largest mobility of
/// the contact network stays below one; in a pile that mobility is the sum over all the
/// contacts a grain has (about 8 times the single contact's at φ = 0.798), so at dt = t_c/20
/// the resting pile was not a stable state of the step and the most-contacted grains jittered
/// at the Coulomb bound. The force here is the implicit (backward) one, F = -k_t v_t(t + dt),
/// linearised in this contact's own force with the contact's collective mobility D:
///
///   v_t(t + dt) = v_pred + (dt/2) D (F - F_prev)   (v_pred extrapolated with F_prev, as now)
///   F = (y F_prev - f k_t v_pred) / (1 + y),  y = f k_t D dt / 2,
///
/// F_prev this contact's tangential force at the previous step (projected on the new tangent
/// plane; zero for a new contact), f the in-contact fraction of the window. D is a
/// Gershgorin bound of the contact's row of the network's mobility matrix, the sum of
/// `BodyMobility` times the number of contacts over the two bodies (`networkMobility`), so the
/// linear step is stable for any k_t dt: per eigenmode of mobility a <= D the step map has
/// determinant (y - b)/(1 + y) and trace (1 + 2y - 3b)/(1 + y), b = f k_t a dt/2, inside the
/// unit circle for 0 < b < y + 1/2. At constant relative velocity (a grain creeping under a
/// steady load L) F = -k_t v_t exactly: the steady creep of the viscous law is unchanged; as
/// dt -> 0, F -> -k_t v_t. The Coulomb bound caps the result.
///
/// `networkMobility` D (unit: 1/kg), `dt` the step (s), `fraction` from normalForce.
inline Eigen::Vector3d tangentialForce(const TangentialModel& law, double normalForceValue,
                                       const Eigen::Vector3d& relativeVelocity, const Eigen::Vector3d& normal,
                                       const Eigen::Vector3d& previousForce, double networkMobility, double dt,
                                       double fraction) {
  const Eigen::Vector3d vt = relativeVelocity - relativeVelocity.dot(normal) * normal;
  const Eigen::Vector3d previous = previousForce - previousForce.dot(normal) * normal;
  const double damping = fraction * law.damping;
  const double y = 0.5 * damping * networkMobility * dt;
  Eigen::Vector3d ft = (y * previous - damping * vt) / (1.0 + y);
  const double bound = law.friction * std::abs(normalForceValue);
  const double magnitude2 = ft.squaredNorm();
  if (magnitude2 > bound * bound) ft *= bound / std::sqrt(magnitude2);
  return ft;
}

/// Tangential force on A (unit: N) of a Cundall-Strack spring with Coulomb slip, and the new
/// elastic displacement ξ (unit: m) in `displacement`:
///
///   ξ' = ξ turned into the new tangent plane (its length kept),  ξ'' = ξ' + f v_t dt,
///   F_t = -k_s ξ'' - f γ_t v_t,  and if |F_t| > μ |F_n|: F_t scaled to μ |F_n| and
///   ξ'' = -(F_t + f γ_t v_t) / k_s (the spring stretched no further than slip allows).
///
/// Why turned, not only projected: a contact that rolls over a curved surface turns its
/// tangent plane, and the stored displacement must follow it (projection alone would shrink
/// it at every step); LAMMPS's hooke/history and LIGGGHTS do the same. Below the Coulomb bound
/// a steady load holds the contact still (ξ grows until k_s ξ balances it); the viscous law
/// (tangentialForce) creeps at v_t = F / k_t under the same load. The spring and its dashpot
/// are explicit: the spring's limit on dt (models.hpp) includes both. `fraction` f as in
/// tangentialForce: the in-contact share of the step's window.
inline Eigen::Vector3d springTangentialForce(const TangentialModel& law, const TangentialInput& c,
                                             const Eigen::Vector3d& previousDisplacement, Eigen::Vector3d& displacement) {
  const Eigen::Vector3d& n = c.normal;
  const Eigen::Vector3d vt = c.relativeVelocity - c.relativeVelocity.dot(n) * n;
  Eigen::Vector3d xi = previousDisplacement - previousDisplacement.dot(n) * n;
  const double before = previousDisplacement.squaredNorm(), after = xi.squaredNorm();
  if (after > 0.0) xi *= std::sqrt(before / after);
  xi += c.fraction * c.dt * vt;
  const Eigen::Vector3d viscous = c.fraction * law.damping * vt;
  Eigen::Vector3d ft = -law.stiffness * xi - viscous;
  const double bound = law.friction * std::abs(c.normalForce);
  const double magnitude2 = ft.squaredNorm();
  if (magnitude2 > bound * bound) {
    ft *= bound / std::sqrt(magnitude2);
    xi = -(ft + viscous) / law.stiffness;
  }
  displacement = xi;
  return ft;
}

/// One contact as an engine sees it after collision detection: its geometry, the relative
/// velocity of A's material point over B's (at t + dt, extrapolated), its history (zero for a
/// new contact) and its network mobilities (1/kg).
struct ContactInput {
  double overlap = 0.0;                                        ///< δ (unit: m)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();           ///< from B to A
  Eigen::Vector3d relativeVelocity = Eigen::Vector3d::Zero();  ///< (unit: m/s)
  ContactHistory previous;                                     ///< the last step's, as the law lays it out
  double normalMobility = 0.0, tangentialMobility = 0.0;       ///< D (unit: 1/kg)
};

/// What the law gives one contact over one step.
struct ContactForce {
  double normalForce = 0.0;                               ///< F_n on A along n (unit: N)
  Eigen::Vector3d tangential = Eigen::Vector3d::Zero();  ///< F_t on A (unit: N)
  double fraction = 0.0;  ///< in-contact share of the window; 0: the window does not reach it, no force
  ContactHistory history;  ///< the next step's (its first PairLaw::historySize values)
};

/// The law on one contact: the normal spring and dashpot over the impulse window, then the
/// tangential model. Both engines call this, and only this, for every contact.
///
/// `Paper`: the paper's layout (eq. 3's F_t in values 0-2, the dashpot's force in 3) known at
/// compile time, so that the history is read and written at fixed offsets (evaluate takes it
/// for every law with that layout; a DEM step was 5% slower through the run-time slots).
template <bool Paper>
inline ContactForce evaluateLaid(const PairLaw& law, const ContactInput& c, double dt) {
  ContactForce out;
  const int slot = Paper ? 3 : law.dampingSlot;
  const double previousDamping = slot >= 0 ? c.previous.values[static_cast<std::size_t>(slot)] : 0.0;
  const NormalContact normal =
      normalForce(law, c.overlap, c.relativeVelocity.dot(c.normal), dt, previousDamping, c.normalMobility);
  out.fraction = normal.fraction;
  if (!(normal.fraction > 0.0)) return out;
  out.normalForce = normal.force;
  if (slot >= 0) out.history.values[static_cast<std::size_t>(slot)] = normal.damping;
  // The paper's kernel called directly (inlined: a tenth of a DEM step went to the indirect
  // call), any other through its pointer.
  const TangentialKernel kernel = law.tangential.kernel;
  if (Paper || kernel == &viscousTangentialForce) {
    out.tangential = tangentialForce(law.tangential, normal.force, c.relativeVelocity, c.normal,
                                     Eigen::Map<const Eigen::Vector3d>(c.previous.values.data()), c.tangentialMobility,
                                     dt, normal.fraction);
    Eigen::Map<Eigen::Vector3d> history(out.history.values.data());
    history = out.tangential;
  } else if (kernel != &noTangentialForce) {
    const TangentialInput in{normal.force, c.relativeVelocity, c.normal, c.tangentialMobility, dt, normal.fraction};
    out.tangential = kernel(law.tangential, in, c.previous.values.data(), out.history.values.data());
  }
  return out;
}

inline ContactForce evaluate(const PairLaw& law, const ContactInput& c, double dt) {
  return law.tangential.kernel == &viscousTangentialForce && law.dampingSlot == 3 ? evaluateLaid<true>(law, c, dt)
                                                                                   : evaluateLaid<false>(law, c, dt);
}

}  // namespace interlock::contact
