// Tier 2: engine-level physical checks against closed forms, run for every engine with the
// same bodies and tolerances (issues: contact law and DEM; Bullet engine).
#include <gtest/gtest.h>

#include <cmath>

#include "contact/contact_law.hpp"
#include "engine_fixtures.hpp"

using namespace interlock;
using namespace interlock::testing;

namespace {

constexpr double kPi = 3.14159265358979323846;

class EnginePhysics : public ::testing::TestWithParam<std::string> {
 protected:
  std::unique_ptr<engine::Engine> make(const WorldSpec& w) { return engine::makeEngine(GetParam(), w); }
};

// Two equal spheres approaching head-on at ±v along x, no gravity, no container.
WorldSpec headOn(double v, const contact::ContactLawSettings& law = {}) {
  WorldSpec w = emptyWorld(1.0);
  w.law = law;
  w.law.tangential = false;
  GrainState a, b;
  a.position = Vec3(-0.0051, 0, 0);
  a.velocity = Vec3(v, 0, 0);
  b.position = Vec3(0.0051, 0, 0);
  b.velocity = Vec3(-v, 0, 0);
  w.grains = {a, b};
  return w;
}

double sphereGap(const engine::Engine& e) {
  return kDiameter - (e.grain(0).position - e.grain(1).position).norm();
}

// The phases of the onset within a step: shifting one body by a fraction of the distance the
// pair closes in one step moves the onset through the whole step.
constexpr int kPhases = 8;
double phaseShift(double dt, int phase, double closingSpeed) { return closingSpeed * dt * phase / kPhases; }

struct PhaseErrors {
  double worstRestitution = 0.0, worstContactTime = 0.0;
};

PhaseErrors headOnOverPhases(const std::string& engineName, double fraction, bool dampingForStep) {
  PhaseErrors out;
  contact::ContactLawSettings law;
  law.dampingForStep = dampingForStep;
  const double tc = contact::contactTime(0.5 * mass(headOn(1.0)), law);
  for (int phase = 0; phase < kPhases; ++phase) {
    WorldSpec w = headOn(1.0, law);
    w.grains[1].position.x() += phaseShift(tc / fraction, phase, 2.0);
    auto e = engine::makeEngine(engineName, w);
    const CollisionResult r = collide(*e, tc / fraction, 0, sphereGap);
    out.worstRestitution = std::max(out.worstRestitution, std::abs(-r.velocityOut.x() / law.restitution - 1.0));
    out.worstContactTime = std::max(out.worstContactTime, std::abs(r.contactTime / tc - 1.0));
  }
  return out;
}

}  // namespace

TEST_P(EnginePhysics, HeadOnRestitutionIsRightAtEveryPhaseOfTheOnset) {
  // The target: |e - ε|/ε <= 0.5% at dt = t_c/20 whatever the phase of the onset and
  // end within a step, and at non-integer step counts. Before the windowed force the error
  // swung between 2% and 9% with the phase (first order in dt); the step-calibrated γ_n
  // removes the remaining 2.2% bulk error of the scheme at t_c/20. Contact time within 1%.
  // At the shipped default t_c/10 (chosen on the packing's accuracy, docs/dashpots.md) the
  // binary collision is coarser: measured worst 0.98% in e and 1.25% in contact time; the
  // bounds 1% and 1.5% hold that figure (a regression beyond it fails).
  for (double fraction : {10.0, 10.25, 10.5, 10.75, 20.0, 20.25, 20.5, 20.75, 33.3, 50.5}) {
    const PhaseErrors e = headOnOverPhases(GetParam(), fraction, true);
    std::printf("  dt = t_c/%-6.2f worst over %d phases: restitution %.2e, contact time %.2e\n", fraction, kPhases,
                e.worstRestitution, e.worstContactTime);
    const bool coarse = fraction < 20.0;
    EXPECT_LT(e.worstRestitution, coarse ? 0.01 : 0.005) << "fraction " << fraction;
    EXPECT_LT(e.worstContactTime, coarse ? 0.015 : 0.01) << "fraction " << fraction;
  }
}

TEST_P(EnginePhysics, HeadOnErrorOfTheContinuumDampingFallsAsTheSquareOfTheStep) {
  // With the continuum γ_n the scheme's own error remains; it must be second order at any
  // phase: non-integer step counts (where the old onset error did not cancel) and the worst
  // of eight phases. Demand a factor > 3 per halving of dt (order > 1.58; the old first-order
  // onset error gave 2), and print the observed order.
  double previous = headOnOverPhases(GetParam(), 25.5, false).worstRestitution;
  for (double fraction : {50.5, 100.5, 200.5}) {
    const double current = headOnOverPhases(GetParam(), fraction, false).worstRestitution;
    std::printf("  dt = t_c/%-6.1f worst restitution error %.3e  observed order %.2f\n", fraction, current,
                std::log2(previous / current));
    EXPECT_GT(previous / current, 3.0) << "fraction " << fraction;
    previous = current;
  }
}

TEST_P(EnginePhysics, SphereThrownAtTheFloorReboundsWithTheWallLaw) {
  // No gravity (so that the only impulse is the contact's), wall m_eff = m.
  WorldSpec w = emptyWorld(1.0);
  w.law.tangential = false;
  w.container = engine::ContainerSpec{0.05, 0.0, std::nullopt};
  GrainState s;
  s.position = Vec3(0, 0, 0.0052);
  s.velocity = Vec3(0, 0, -1.0);
  w.grains = {s};
  const double tc = contact::contactTime(mass(w), w.law);
  auto e = make(w);
  const CollisionResult r = collide(*e, tc / 50, 0, [](const engine::Engine& en) {
    return 0.005 - en.grain(0).position.z();
  });
  EXPECT_LT(std::abs(r.velocityOut.z() / w.law.restitution - 1.0), 0.005);
  EXPECT_LT(std::abs(r.contactTime / tc - 1.0), 0.01);
}

TEST_P(EnginePhysics, FloorReboundIsRightAtEveryPhaseOfTheOnset) {
  // The wall law's γ_n is found for the step the same way (m_eff = m): the sphere thrown at the
  // floor rebounds with ε at every phase of the onset, at t_c/20 and non-integer step counts
  // (the grain-grain target, 0.5%).
  for (double fraction : {20.0, 20.25, 20.5, 20.75, 33.3}) {
    double worst = 0.0;
    for (int phase = 0; phase < kPhases; ++phase) {
      WorldSpec w = emptyWorld(1.0);
      w.law.tangential = false;
      w.container = engine::ContainerSpec{0.05, 0.0, std::nullopt};
      const double tc = contact::contactTime(mass(w), w.law);
      GrainState s;
      s.position = Vec3(0, 0, 0.0052 + phaseShift(tc / fraction, phase, 1.0));
      s.velocity = Vec3(0, 0, -1.0);
      w.grains = {s};
      auto e = make(w);
      const CollisionResult r = collide(*e, tc / fraction, 0, [](const engine::Engine& en) {
        return 0.005 - en.grain(0).position.z();
      });
      worst = std::max(worst, std::abs(r.velocityOut.z() / w.law.restitution - 1.0));
    }
    std::printf("  dt = t_c/%-6.2f worst floor restitution error over %d phases %.2e\n", fraction, kPhases, worst);
    EXPECT_LT(worst, 0.005) << "fraction " << fraction;
  }
}

TEST_P(EnginePhysics, OffCentreClumpCollisionIsRightAtEveryPhaseOfTheOnset) {
  // Two φ = 0.494 clumps meeting arm to arm off their centres: the restitution is not ε here
  // (the contact sees a smaller mass), so the reference is the same collision at t_c/400. At
  // t_c/20 and non-integer step counts, the worst of 8 onset phases must change the velocity
  // that the collision gives grain 0 by at most 0.5% of that change (the target of the central
  // collision; measured 0.28%).
  auto outcome = [&](double fraction, double shift) {
    WorldSpec w = emptyWorld(0.494);
    w.law.tangential = false;
    GrainState a, b;
    a.position = Vec3(-0.0075, 0.002, 0.0);
    a.velocity = Vec3(1.0, 0, 0);
    b.position = Vec3(0.0075 + shift, -0.002, 0.0);
    b.velocity = Vec3(-1.0, 0, 0);
    b.orientation = engine::Quat(Eigen::AngleAxisd(0.3, Vec3(0, 0, 1)));
    w.grains = {a, b};
    auto e = make(w);
    const double dt = engine::stableTimeStep(w, fraction);
    for (int s = 0; s < static_cast<int>(400 * fraction); ++s) e->step(dt);  // 400 contact times: met and parted
    return std::make_pair(e->grain(0).velocity - Vec3(1.0, 0, 0), dt);
  };
  const Vec3 reference = outcome(400.0, 0.0).first;
  ASSERT_GT(reference.norm(), 0.5) << "the clumps must collide";
  for (double fraction : {20.0, 20.25, 20.5, 20.75}) {
    double worst = 0.0;
    const double dt = outcome(fraction, 0.0).second;
    for (int phase = 0; phase < kPhases; ++phase)
      worst = std::max(worst, (outcome(fraction, phaseShift(dt, phase, 2.0)).first - reference).norm() / reference.norm());
    std::printf("  dt = t_c/%-6.2f worst off-centre velocity-change error over %d phases %.2e\n", fraction, kPhases, worst);
    EXPECT_LT(worst, 0.005) << "fraction " << fraction;
  }
}

TEST_P(EnginePhysics, GrainAtRestOnTheFloorSinksByItsWeightOverTheStiffness) {
  // Static overlap m g / k_n within 0.1%: a sphere, and a grain standing on one arm.
  for (double phi : {1.0, 0.798}) {
    WorldSpec w = emptyWorld(phi);
    w.container = engine::ContainerSpec{0.05, 0.0, std::nullopt};
    w.gravity = Vec3(0, 0, -9.81);
    GrainState s;
    const double lowest = phi == 1.0 ? 0.005 : -w.shape.childCenters[6].z() + w.shape.childRadii[6];
    s.position = Vec3(0, 0, lowest + 1e-6);
    w.grains = {s};
    auto e = make(w);
    const double dt = engine::stableTimeStep(w, 20);
    for (double t = 0; t < 0.05; t += dt) e->step(dt);
    const double expected = mass(w) * 9.81 / w.law.normalStiffness;
    EXPECT_NEAR(totalOverlap(*e) / expected, 1.0, 1e-3) << "phi = " << phi;
  }
}

TEST_P(EnginePhysics, ElasticFrictionlessCollisionConservesKineticEnergy) {
  // ε = 1, μ = 0: off-centre collision of two clumps, translation and rotation; 1e-4 at t_c/100.
  contact::ContactLawSettings law;
  law.restitution = 1.0;
  WorldSpec w = emptyWorld(0.621);
  w.law = law;
  w.law.tangential = false;
  GrainState a, b;
  a.position = Vec3(-0.008, 0.002, 0.001);
  a.velocity = Vec3(1.0, 0, 0);
  a.orientation = engine::Quat(Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()));
  b.position = Vec3(0.008, -0.002, 0);
  b.velocity = Vec3(-1.0, 0, 0);
  w.grains = {a, b};
  auto e = make(w);
  const double before = kineticEnergy(*e, w);
  const double dt = engine::stableTimeStep(w, 100);
  int touched = 0;
  for (int s = 0; s < 20000; ++s) {
    e->step(dt);
    int contacts = 0;
    e->refreshContacts();
    e->forEachContact([&](const engine::ContactRecord&) { ++contacts; });
    if (contacts > 0) ++touched;
    if (touched > 0 && contacts == 0) break;
  }
  ASSERT_GT(touched, 10) << "the grains never collided";
  EXPECT_NEAR(kineticEnergy(*e, w) / before, 1.0, 1e-4);
}

TEST_P(EnginePhysics, FreelySpinningGrainKeepsItsAngularMomentum) {
  // A grain of the family (isotropic inertia) spinning freely: L and ω are constant.
  WorldSpec w = emptyWorld(0.621);
  GrainState s;
  s.angularVelocity = Vec3(30.0, -20.0, 5.0);
  s.orientation = engine::Quat(Eigen::AngleAxisd(0.4, Vec3(1, 1, 0).normalized()));
  w.grains = {s};
  auto e = make(w);
  const Vec3 l0 = angularMomentum(*e, w);
  for (int i = 0; i < 20000; ++i) e->step(1e-5);
  EXPECT_LT((angularMomentum(*e, w) - l0).norm() / l0.norm(), 1e-12);
  // The orientation advanced by |ω| t about ω.
  const engine::Quat expected = engine::Quat(Eigen::AngleAxisd(s.angularVelocity.norm() * 0.2, s.angularVelocity.normalized())) * s.orientation;
  EXPECT_LT(e->grain(0).orientation.angularDistance(expected), 1e-9);
}

// One step of the isotropic free rotation (engine::rotateFreely, both engines) turns the grain
// by the exact rotation of angle |ω| dt about ω, ω = L / I: checked on three body vectors against
// Rodrigues' formula (not the quaternion construction the code uses), from 1e-9 rad to 2 rad,
// within 1e-15 of the unit vectors' length (a few roundings). An angular velocity taken from the
// moments wrongly (3 / trace of 2 instead of the mean moment, the axis rotated, a sign) misses
// by 1e-10 or more at every angle (checked: the moments' sum for their mean fails every angle).
TEST(FreeRotation, IsotropicStepIsTheExactRotationAtEveryAngle) {
  const Vec3 moments(2.0e-6, 2.0e-6, 2.0e-6);
  const Vec3 axis = Vec3(1.0, 2.0, -0.5).normalized();
  const engine::Quat q0(Eigen::AngleAxisd(0.7, Vec3(0.3, -1.0, 0.2).normalized()));
  const double dt = 1e-5;
  for (double angle : {1e-9, 1e-5, 1e-3, 0.02, 0.0632, 0.0633, 0.3, 2.0}) {
    const Vec3 angularMomentum = axis * (angle / dt) * moments.x();
    const engine::Quat got = engine::rotateFreely(q0, angularMomentum, moments, true, dt);
    for (int k = 0; k < 3; ++k) {
      const Vec3 body = Vec3::Unit(k);
      const Vec3 v = q0 * body;  // the body vector in the world before the step
      const Vec3 rodrigues = v * std::cos(angle) + axis.cross(v) * std::sin(angle) +
                             axis * axis.dot(v) * (1.0 - std::cos(angle));
      EXPECT_LT((got * body - rodrigues).norm(), 1e-15) << "angle " << angle << ", body vector " << body.transpose();
    }
  }
}

TEST_P(EnginePhysics, FreelySpinningAnisotropicClumpKeepsItsAngularMomentum) {
  // Both engines rotate with engine::rotateFreely. Bullet's own update (ω += I⁻¹T dt, then the
  // exponential map, with or without its gyroscopic step) gave |ΔL|/|L| = 2.7e-4 here.
  // An anisotropic clump (two overlapping spheres, exact union inertia) spinning about a
  // non-principal axis: L is conserved to rounding, the energy stays bounded (symplectic).
  WorldSpec w;
  geometry::GrainShape& g = w.shape;
  const std::vector<geometry::Sphere> spheres = {{Vec3(-0.003, 0, 0), 0.004}, {Vec3(0.003, 0, 0), 0.004}};
  const geometry::UnionProperties p = geometry::unionProperties(spheres);
  for (const auto& s : spheres) {
    g.childCenters.push_back(s.center - p.centroid);
    g.childRadii.push_back(s.radius);
  }
  g.volume = p.volume;
  g.inertiaOverMass = p.inertiaPerDensity / p.volume;
  g.maxChildOffset = 0.003;
  g.diameter = 2 * std::cbrt(3 * p.volume / (4 * kPi));
  w.law.tangential = false;
  GrainState s;
  s.angularVelocity = Vec3(30.0, 20.0, 5.0);
  w.grains = {s};
  auto e = make(w);
  const Vec3 l0 = angularMomentum(*e, w);
  const double k0 = kineticEnergy(*e, w);
  const double dt = 1e-5;
  double worstEnergy = 0.0;
  for (int i = 0; i < 20000; ++i) {
    e->step(dt);
    worstEnergy = std::max(worstEnergy, std::abs(kineticEnergy(*e, w) / k0 - 1.0));
  }
  EXPECT_LT((angularMomentum(*e, w) - l0).norm() / l0.norm(), 1e-10);
  EXPECT_LT(worstEnergy, 1e-3);
  // The body really tumbles: ω is not constant for an anisotropic body.
  EXPECT_GT((e->grain(0).angularVelocity - s.angularVelocity).norm(), 1.0);
}

TEST_P(EnginePhysics, OffCentreClumpCollisionConservesMomenta) {
  WorldSpec w = emptyWorld(0.494);
  GrainState a, b;
  a.position = Vec3(-0.009, 0.003, -0.002);
  a.velocity = Vec3(1.5, 0, 0.1);
  a.angularVelocity = Vec3(10, -20, 5);
  b.position = Vec3(0.009, -0.003, 0.001);
  b.velocity = Vec3(-1.0, 0.2, 0);
  b.orientation = engine::Quat(Eigen::AngleAxisd(0.7, Vec3(0, 1, 1).normalized()));
  w.grains = {a, b};
  auto e = make(w);
  const Vec3 p0 = linearMomentum(*e, w), l0 = angularMomentum(*e, w);
  const double dt = engine::stableTimeStep(w, 50);
  long contactSteps = 0;
  for (int s = 0; s < 6000; ++s) {
    e->step(dt);
    e->refreshContacts();
    e->forEachContact([&](const engine::ContactRecord&) { ++contactSteps; });
  }
  ASSERT_GT(contactSteps, 20) << "the grains never collided";
  EXPECT_LT((linearMomentum(*e, w) - p0).norm() / p0.norm(), 1e-10);
  EXPECT_LT((angularMomentum(*e, w) - l0).norm() / l0.norm(), 1e-10);
}

TEST_P(EnginePhysics, ObliqueSlidingImpactMatchesCoulomb) {
  // Chung & Ooi (2011) tests 4 and 6 in spirit: a sphere hits the floor at v_n = 1 m/s with
  // v_t = 5 m/s. The slip stays large, so |F_t| = μ|F_n| throughout: the tangential impulse is
  // μ ∫|F_n| dt, with ∫|F_n| dt from the closed-form spring-dashpot (attractive tail counted
  // by its magnitude, as the law bounds F_t by μ|F_n|). At dt = t_c/100 (at t_c/50 the kink
  // of |F_n| where the dashpot turns it attractive costs 0.6%; the error falls with dt).
  WorldSpec w = emptyWorld(1.0);
  w.container = engine::ContainerSpec{0.05, 0.0, std::nullopt};
  GrainState s;
  s.position = Vec3(0, 0, 0.0051);
  s.velocity = Vec3(5.0, 0, -1.0);
  w.grains = {s};
  const double m = mass(w), r = 0.005, k = w.law.normalStiffness;
  const double gamma = contact::normalDamping(m, w.law);
  const double tc = contact::contactTime(m, w.law);
  // Closed form: δ(t) = (v/ω_d) e^{-βt} sin(ω_d t), β = γ/2m, |F| = |k δ + γ δ'|.
  const double beta = gamma / (2 * m), omegaD = kPi / tc;
  double absImpulse = 0.0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double t = (i + 0.5) * tc / n;
    const double delta = std::exp(-beta * t) * std::sin(omegaD * t) / omegaD;
    const double rate = std::exp(-beta * t) * (std::cos(omegaD * t) - beta / omegaD * std::sin(omegaD * t));
    absImpulse += std::abs(k * delta + gamma * rate) * tc / n;
  }
  const double dvt = w.law.friction * absImpulse / m;
  auto e = make(w);
  const CollisionResult c = collide(*e, tc / 100, 0, [](const engine::Engine& en) {
    return 0.005 - en.grain(0).position.z();
  });
  EXPECT_NEAR((5.0 - c.velocityOut.x()) / dvt, 1.0, 0.005);
  // Spin from the tangential impulse at the contact point: ω_y r = (5/2) Δv_t for a solid sphere.
  EXPECT_NEAR(c.angularVelocityOut.y() * r / (2.5 * dvt), 1.0, 0.005);
  EXPECT_NEAR(c.velocityOut.z() / w.law.restitution, 1.0, 0.005);
}

// The tangential models on the floor (issue: extension points), against closed forms.
//
// A dimer of two overlapping spheres lying along x on the floor, under gravity tilted by a along
// x: the horizontal load m a at its centre, the same in both engines as a push (gravity is the
// one uniform body force the engines have). Pushed along its axis it cannot roll (tipping needs
// a > g), so the closed forms are those of a block: below μ g the spring holds it still and
// the viscous law lets it creep at v = m a / (2 k_t) (two floor contacts, each -k_t v); above
// μ g it slides at a - μ g whatever the model.
WorldSpec dimerOnTheFloor(double push, const std::string& tangentialModel) {
  WorldSpec w;
  const double r = 0.004;
  w.shape = geometry::makeGrainFromSpheres({{Vec3(-0.6 * r, 0, 0), r}, {Vec3(0.6 * r, 0, 0), r}});
  w.container = engine::ContainerSpec{0.05, 0.0, std::nullopt};
  w.gravity = Vec3(push, 0, -9.81);
  w.law.tangentialModel = tangentialModel;
  GrainState s;
  s.position = Vec3(0, 0, r - mass(w) * 9.81 / (2 * w.law.normalStiffness));  // at its resting overlap
  w.grains = {s};
  return w;
}

// The centre's x after `seconds` at dt, starting from rest.
std::vector<double> slide(engine::Engine& e, double dt, double seconds, int samples) {
  std::vector<double> x;
  const long steps = std::lround(seconds / dt);
  for (long i = 1; i <= steps; ++i) {
    e.step(dt);
    if (i % (steps / samples) == 0) x.push_back(e.grain(0).position.x());
  }
  return x;
}

TEST_P(EnginePhysics, BelowTheCoulombBoundTheSpringHoldsAndTheViscousLawCreeps) {
  const double g = 9.81, push = 0.2 * g;  // half the bound μ g (μ = 0.4)
  for (const char* model : {"spring", "viscous"}) {
    WorldSpec w = dimerOnTheFloor(push, model);
    // The spring with a dashpot (ζ ~ 0.4): alone it would ring undamped around its stretch.
    w.law.springDamping = 20.0;
    auto e = make(w);
    const double dt = engine::stableTimeStep(w, 20);
    // After 0.05 s the contacts have settled; then over 0.05 s more:
    const std::vector<double> x = slide(*e, dt, 0.1, 2);
    const double moved = x[1] - x[0];
    if (std::string(model) == "spring") {
      // Held: the spring stretched by m a / (2 k_s) ~ 1e-9 m, not moving at all after it.
      EXPECT_LT(std::abs(moved), 1e-10) << model;
    } else {
      const double creep = mass(w) * push / (2 * w.law.tangentialDamping);
      EXPECT_NEAR(moved / (creep * 0.05), 1.0, 0.01) << model;
    }
  }
}

TEST_P(EnginePhysics, AboveTheCoulombBoundEitherModelSlidesAtTheCoulombAcceleration) {
  const double g = 9.81, push = 0.6 * g;
  for (const char* model : {"spring", "viscous"}) {
    const WorldSpec w = dimerOnTheFloor(push, model);
    auto e = make(w);
    const double dt = engine::stableTimeStep(w, 20);
    const std::vector<double> x = slide(*e, dt, 0.06, 3);  // at 0.02, 0.04, 0.06 s
    // Constant acceleration from the second difference (the onset's transient is over by 0.02 s).
    const double acceleration = (x[2] - 2 * x[1] + x[0]) / (0.02 * 0.02);
    EXPECT_NEAR(acceleration / (push - w.law.friction * g), 1.0, 0.01) << model;
  }
}

TEST_P(EnginePhysics, TheTangentialSpringOscillatesWithTheGrainsRotationIncluded) {
  // A sphere at rest on the floor, given a small horizontal speed: the contact point's
  // displacement u obeys ü = -k_s u (1/m + r²/I) = -(7/2) (k_s/m) u, the rotation included; the
  // centre's velocity oscillates with that period (2π sqrt(2m / 7k_s)), 1.87 times shorter
  // than sqrt(m/k_s)'s. Small: k_s u stays below μ m g, so nothing slips.
  WorldSpec w = emptyWorld(1.0);
  w.container = engine::ContainerSpec{0.05, 0.0, std::nullopt};
  w.gravity = Vec3(0, 0, -9.81);
  w.law.tangentialModel = "spring";
  const double m = mass(w), k = w.law.springStiffness;
  GrainState s;
  s.position = Vec3(0, 0, 0.005 - m * 9.81 / w.law.normalStiffness);
  s.velocity = Vec3(1e-4, 0, 0);
  w.grains = {s};
  auto e = make(w);
  const double period = 2 * kPi * std::sqrt(2 * m / (7 * k));
  const double dt = period / 400;
  // The times of the velocity's minima, interpolated by a parabola through three samples.
  std::vector<double> v, minima;
  for (int i = 0; i < 4000; ++i) {
    e->step(dt);
    v.push_back(e->grain(0).velocity.x());
    const std::size_t n = v.size();
    if (n >= 3 && v[n - 2] < v[n - 3] && v[n - 2] <= v[n - 1]) {
      const double curvature = v[n - 3] - 2 * v[n - 2] + v[n - 1];
      minima.push_back(e->time() - dt + 0.5 * dt * (v[n - 3] - v[n - 1]) / curvature);
    }
  }
  ASSERT_GE(minima.size(), 6u);
  const double measured = (minima.back() - minima[1]) / static_cast<double>(minima.size() - 2);
  EXPECT_NEAR(measured / period, 1.0, 0.005);
}

INSTANTIATE_TEST_SUITE_P(AllEngines, EnginePhysics, ::testing::ValuesIn(engine::engineNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
