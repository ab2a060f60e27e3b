// Tier 1: the pure contact kernels (src/contact/collision.hpp) against closed forms, and the
// law's composition from sub-models (src/contact/contact_law.hpp). Both engines and the
// analysis's recount call these kernels, so a sign or a factor wrong here is wrong everywhere;
// these tests pin each by hand-computed values. Tolerances are rounding (1e-15 relative on
// quantities of order one, scaled by the lengths involved).

#include <gtest/gtest.h>

#include <cmath>

#include "contact/collision.hpp"
#include "contact/contact_law.hpp"
#include "contact/models.hpp"

namespace interlock::contact {
namespace {

using Eigen::Vector3d;
constexpr double kTol = 1e-15;

// Two spheres 3-4-5 apart (an arbitrary direction): overlap r_a + r_b - 5, the unit normal
// from B to A, the point midway through the overlap on the line of centres.
TEST(SphereSphere, OverlapNormalAndPointAreTheClosedForms) {
  const Vector3d b(1.0, -2.0, 0.5), a = b + Vector3d(3.0, 0.0, 4.0);
  const double ra = 3.0, rb = 2.5;  // δ = 0.5
  Touch t;
  ASSERT_TRUE(sphereSphere(a, ra, b, rb, 0.0, t));
  EXPECT_NEAR(t.overlap, 0.5, kTol * 10);
  EXPECT_NEAR((t.normal - Vector3d(0.6, 0.0, 0.8)).norm(), 0.0, kTol);
  // Midway between B's deepest point inside A (b + n r_b) and A's inside B (a - n r_a).
  const Vector3d expected = 0.5 * ((b + t.normal * rb) + (a - t.normal * ra));
  EXPECT_NEAR((t.point - expected).norm(), 0.0, 10 * kTol);
  // Swapping A and B flips the normal and keeps the point.
  Touch s;
  ASSERT_TRUE(sphereSphere(b, rb, a, ra, 0.0, s));
  EXPECT_NEAR((s.normal + t.normal).norm(), 0.0, kTol);
  EXPECT_NEAR((s.point - t.point).norm(), 0.0, 10 * kTol);
}

// The reach: spheres apart by g are found only if g < reach, with overlap −g.
TEST(SphereSphere, ApartSpheresAreFoundOnlyWithinTheReach) {
  const Vector3d b(0.0, 0.0, 0.0), a(0.0, 2.25, 0.0);  // radii 1 and 1: gap 0.25
  Touch t;
  EXPECT_FALSE(sphereSphere(a, 1.0, b, 1.0, 0.0, t));
  EXPECT_FALSE(sphereSphere(a, 1.0, b, 1.0, 0.25, t));  // exactly at the reach: not within it
  ASSERT_TRUE(sphereSphere(a, 1.0, b, 1.0, 0.2500001, t));
  EXPECT_NEAR(t.overlap, -0.25, kTol);
  EXPECT_NEAR((t.normal - Vector3d::UnitY()).norm(), 0.0, kTol);
}

TEST(SphereSphere, CoincidentCentresGetTheNormalPlusX) {
  Touch t;
  ASSERT_TRUE(sphereSphere(Vector3d(1, 1, 1), 0.5, Vector3d(1, 1, 1), 0.5, 0.0, t));
  EXPECT_EQ(t.overlap, 1.0);
  EXPECT_EQ(t.normal, Vector3d::UnitX());
}

// A sphere of radius 0.1 near the cylinder (R = 1), the floor (z = 0.2) and the lid (z = 2).
TEST(Walls, OverlapsAndNormalsAreTheClosedForms) {
  const Walls walls{1.0, 0.2, true, 2.0};
  const Vector3d p(0.6, 0.8 * 0.9, 0.25);  // ρ = sqrt(0.36 + 0.5184)
  const double r = 0.1, rho = std::sqrt(0.36 + 0.5184);
  const WallOverlaps o = wallOverlaps(p, r, walls);
  EXPECT_NEAR(o.rho, rho, kTol);
  EXPECT_NEAR(o.overlap[kCylinderSlot], rho + r - 1.0, kTol);
  EXPECT_NEAR(o.overlap[kFloorSlot], 0.2 - (0.25 - 0.1), kTol);  // 0.05 into the floor
  EXPECT_NEAR(o.overlap[kLidSlot], 0.25 + 0.1 - 2.0, kTol);
  const Touch cylinder = wallTouch(p, r, o, kCylinderSlot);
  EXPECT_NEAR((cylinder.normal - Vector3d(-p.x() / rho, -p.y() / rho, 0.0)).norm(), 0.0, kTol);
  const Touch floor = wallTouch(p, r, o, kFloorSlot);
  EXPECT_EQ(floor.normal, Vector3d::UnitZ());
  // Midway between the sphere's lowest point (z = 0.15) and the floor (z = 0.2).
  EXPECT_NEAR((floor.point - Vector3d(p.x(), p.y(), 0.175)).norm(), 0.0, kTol);
  EXPECT_EQ(wallTouch(p, r, o, kLidSlot).normal, Vector3d(0.0, 0.0, -1.0));
  // The cylinder's point lies on the radial line, midway through the overlap.
  const double mid = rho + r - 0.5 * o.overlap[kCylinderSlot];
  EXPECT_NEAR((cylinder.point - Vector3d(p.x() / rho * mid, p.y() / rho * mid, p.z())).norm(), 0.0, 10 * kTol);
}

TEST(Walls, AnOpenTopHasNoLidOverlap) {
  const WallOverlaps o = wallOverlaps(Vector3d(0.0, 0.0, 1e6), 0.1, Walls{1.0, 0.0, false, 0.0});
  EXPECT_TRUE(std::isinf(o.overlap[kLidSlot]) && o.overlap[kLidSlot] < 0.0);
  // A sphere on the axis: the cylinder's normal is +x, not NaN.
  EXPECT_EQ(wallTouch(Vector3d(0.0, 0.0, 1.0), 0.1, wallOverlaps(Vector3d(0.0, 0.0, 1.0), 0.1, Walls{1.0, 0.0, false, 0.0}),
                      kCylinderSlot).normal,
            Vector3d::UnitX());
}

// The composition: without friction the tangential model is "none" (zero force, and the
// engines count no tangential call); with it, evaluate gives eq. (3) through tangentialForce.
TEST(Composition, FrictionSelectsTheTangentialModel) {
  ContactLawSettings s;
  s.tangential = false;
  EXPECT_TRUE(makePairLaw(0.01, s).tangential.none());
  s.tangential = true;
  const PairLaw law = makePairLaw(0.01, s);
  ASSERT_FALSE(law.tangential.none());
  EXPECT_EQ(law.tangential.friction, s.friction);
  EXPECT_EQ(law.tangential.damping, s.tangentialDamping);

  ContactInput in;
  in.overlap = 1e-5;
  in.normal = Vector3d::UnitZ();
  in.relativeVelocity = Vector3d(1e-3, 0.0, -0.01);  // sliding slowly along x while approaching
  const ContactForce f = evaluate(law, in, 0.0);
  // dt = 0: the instantaneous law, F_n = k_n δ + γ_n dδ/dt, F_t = -k_t v_t (below μ F_n here).
  EXPECT_NEAR(f.normalForce, s.normalStiffness * 1e-5 + law.damping.gamma * 0.01, 1e-12);
  EXPECT_NEAR((f.tangential - Vector3d(-s.tangentialDamping * 1e-3, 0.0, 0.0)).norm(), 0.0, 1e-15);
  s.tangential = false;
  EXPECT_EQ(evaluate(makePairLaw(0.01, s), in, 0.0).tangential, Vector3d::Zero());
  // Frictionless walls have the model "none" in the wall law only.
  ContactLawSettings walls;
  walls.frictionalWalls = false;
  const StepLaws laws(0.02, 0.0, walls);
  EXPECT_FALSE(laws.grain().tangential.none());
  EXPECT_TRUE(laws.wall().tangential.none());
}

// The spring kernel (springTangentialForce) at constant sliding speed against its closed form:
// ξ = v t and F_t = -k_s v t while k_s v t < μ F_n; from then on |F_t| = μ F_n, and ξ stays at
// the stretch the bound allows, so that the force falls back as soon as the motion reverses.
TEST(SpringModel, StretchesUntilTheCoulombBoundThenSlips) {
  TangentialModel law;
  law.kernel = &springTangentialKernel;
  law.friction = 0.4;
  law.stiffness = 1000.0;
  TangentialInput in;
  in.normalForce = 1.0;  // bound 0.4 N: reached at ξ = 0.4 mm
  in.relativeVelocity = Vector3d(1e-3, 0.0, 0.0);
  in.dt = 1e-2;
  in.fraction = 1.0;
  std::array<double, 3> history{};
  Vector3d f;
  for (int step = 1; step <= 60; ++step) {  // the bound from step 40
    std::array<double, 3> next{};
    f = springTangentialKernel(law, in, history.data(), next.data());
    history = next;
    const double stretch = std::min(step * 1e-5, 4e-4);
    EXPECT_NEAR(f.x(), -1000.0 * stretch, 1e-12) << "step " << step;
    EXPECT_NEAR(history[0], stretch, 1e-15) << "step " << step;
  }
  // Reversed: the spring unloads from the bound at once (no creep back through zero first).
  in.relativeVelocity = -in.relativeVelocity;
  std::array<double, 3> next{};
  f = springTangentialKernel(law, in, history.data(), next.data());
  EXPECT_NEAR(f.x(), -0.4 + 1000.0 * 1e-5, 1e-12);
}

TEST(SpringModel, DisplacementTurnsWithTheContactKeepingItsLength) {
  TangentialModel law;
  law.kernel = &springTangentialKernel;
  law.friction = 1e9;  // never slips
  law.stiffness = 1.0;
  TangentialInput in;
  in.normalForce = 1.0;
  in.fraction = 1.0;
  in.dt = 1.0;  // no motion: only the turn
  const double angle = 0.3;
  in.normal = Vector3d(std::sin(angle), 0.0, std::cos(angle));  // z turned towards x
  const std::array<double, 3> previous{2e-6, 0.0, 0.0};
  std::array<double, 3> next{};
  const Vector3d f = springTangentialKernel(law, in, previous.data(), next.data());
  const Vector3d xi(next[0], next[1], next[2]);
  EXPECT_NEAR(xi.dot(in.normal), 0.0, 1e-20);
  EXPECT_NEAR(xi.norm(), 2e-6, 1e-18);
  EXPECT_NEAR((f + xi).norm(), 0.0, 1e-18);
}

// The table's models give each law its history layout and its own limit on dt.
TEST(ContactModels, EachDeclaresItsHistoryAndItsLimitOnTheStep) {
  ContactLawSettings s;
  const PairLaw paper = makePairLaw(0.01, s);
  EXPECT_EQ(paper.historySize, 4);  // F_t (3), then the dashpot's force
  EXPECT_EQ(paper.dampingSlot, 3);
  s.tangential = false;
  EXPECT_EQ(makePairLaw(0.01, s).historySize, 1);
  EXPECT_EQ(makePairLaw(0.01, s).dampingSlot, 0);
  s.dampingModel = "none";
  EXPECT_EQ(makePairLaw(0.01, s).historySize, 0);
  EXPECT_EQ(makePairLaw(0.01, s).damping.gamma, 0.0);
  // Frictionless walls keep the layout of the grains' law.
  ContactLawSettings walls;
  walls.frictionalWalls = false;
  EXPECT_EQ(makePairLaw(0.02, walls, 0.0, 0.0, true).historySize, 4);
  EXPECT_TRUE(makePairLaw(0.02, walls, 0.0, 0.0, true).tangential.none());

  const ContactMasses masses{1e-3, 2e-4};
  ContactLawSettings viscous;
  EXPECT_EQ(stepLimit(viscous, masses).timeScale, contactTime(1e-3, viscous));  // the normal spring's t_c
  ContactLawSettings spring;
  spring.tangentialModel = "spring";
  spring.springStiffness = 1e8;  // far stiffer than k_n: its half period sets the scale
  EXPECT_NEAR(stepLimit(spring, masses).timeScale / (M_PI * std::sqrt(2e-4 / 1e8)), 1.0, 1e-12);
  EXPECT_NEAR(stepLimit(spring, masses).stabilityLimit / (2 * std::sqrt(2e-4 / 1e8)), 1.0, 1e-12);
  spring.springDamping = 2 * std::sqrt(2e-4 * 1e8);  // ζ = 1: the limit shrinks by sqrt(2) - 1
  EXPECT_NEAR(stepLimit(spring, masses).stabilityLimit / (2 * (std::sqrt(2.0) - 1) * std::sqrt(2e-4 / 1e8)), 1.0, 1e-12);
  spring.tangentialModel = "nonesuch";
  EXPECT_THROW(stepLimit(spring, masses), std::invalid_argument);
}

}  // namespace
}  // namespace interlock::contact
