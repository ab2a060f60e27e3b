// Closed-form checks of the union mass properties and the grain family (issue: foundation).
#include <gtest/gtest.h>

#include <cmath>

#include "geometry/grain.hpp"
#include "geometry/sphere_union.hpp"

using namespace interlock::geometry;

namespace {
constexpr double kPi = 3.14159265358979323846;
// The quadrature's target is 1e-11; these checks demand 1e-9, far inside the 1e-5.
constexpr double kTight = 1e-9;
}  // namespace

TEST(SphereUnion, SingleSphereMatchesClosedForm) {
  const double r = 0.37;
  const UnionProperties p = unionProperties({{Eigen::Vector3d(0.1, -0.2, 0.3), r}});
  const double volume = 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(p.volume / volume, 1.0, kTight);
  EXPECT_NEAR(p.area / (4 * kPi * r * r), 1.0, kTight);
  EXPECT_NEAR((p.centroid - Eigen::Vector3d(0.1, -0.2, 0.3)).norm() / r, 0.0, kTight);
  // I = 2/5 m r² with m = volume (unit density).
  const double inertia = 0.4 * volume * r * r;
  EXPECT_NEAR((p.inertiaPerDensity - inertia * Eigen::Matrix3d::Identity()).norm() / inertia, 0.0, kTight);
}

// Two equal spheres at distance d: the union is twice a sphere minus the lens.
void checkTwoSpheres(const Eigen::Vector3d& axis) {
  const double r = 1.0, d = 1.2;
  const Eigen::Vector3d u = axis.normalized();
  const UnionProperties p = unionProperties({{-0.5 * d * u, r}, {0.5 * d * u, r}});
  const double lens = kPi * (4 * r + d) * (2 * r - d) * (2 * r - d) / 12.0;
  const double volume = 2 * 4.0 / 3.0 * kPi * r * r * r - lens;
  const double capHeight = r - 0.5 * d;
  const double area = 2 * 4 * kPi * r * r - 2 * 2 * kPi * r * capHeight;
  EXPECT_NEAR(p.volume / volume, 1.0, kTight);
  EXPECT_NEAR(p.area / area, 1.0, kTight);
  EXPECT_NEAR(p.centroid.norm(), 0.0, kTight);
}

TEST(SphereUnion, TwoOverlappingSpheresAlongZGiveTheLens) { checkTwoSpheres(Eigen::Vector3d::UnitZ()); }
TEST(SphereUnion, TwoOverlappingSpheresAlongXGiveTheLens) { checkTwoSpheres(Eigen::Vector3d::UnitX()); }
TEST(SphereUnion, TwoOverlappingSpheresObliqueGiveTheLens) { checkTwoSpheres(Eigen::Vector3d(1, 2, 3)); }

TEST(SphereUnion, SphereInsideAnotherAddsNothing) {
  const double r = 1.0;
  const UnionProperties p = unionProperties({{Eigen::Vector3d::Zero(), r}, {Eigen::Vector3d(0.2, 0.1, 0.3), 0.4}});
  EXPECT_NEAR(p.volume / (4.0 / 3.0 * kPi), 1.0, kTight);
  EXPECT_NEAR(p.area / (4.0 * kPi), 1.0, kTight);
  EXPECT_NEAR(p.inertiaPerDensity(0, 0) / (0.4 * 4.0 / 3.0 * kPi), 1.0, kTight);
}

TEST(SphereUnion, AccuracyConvergesWithTheQuadratureTolerance) {
  // Reference: the tightest tolerance; the error must fall as the tolerance tightens,
  // and stay within a small factor of the requested tolerance.
  const std::vector<Sphere> spheres = arrangement(1.2);
  const UnionProperties reference = unionProperties(spheres, {1e-13, 50});
  double previous = 1.0;
  for (double tolerance : {1e-4, 1e-6, 1e-8, 1e-10}) {
    const UnionProperties p = unionProperties(spheres, {tolerance, 50});
    const double error = std::max(std::abs(p.volume / reference.volume - 1.0),
                                  std::abs(p.area / reference.area - 1.0));
    EXPECT_LE(error, 10.0 * tolerance) << "tolerance " << tolerance;
    EXPECT_LE(error, previous) << "tolerance " << tolerance;
    previous = std::max(error, 1e-16);
  }
}

TEST(SphereUnion, NaiveSumOfSpheresDiffersFromTheUnion) {
  // The classic clump bug: summing overlapping spheres overestimates volume and inertia.
  // The union is exact to ~1e-11, so a 1% difference is the bug, not quadrature noise.
  for (double a : {0.7, 1.0, 1.3}) {
    const std::vector<Sphere> spheres = arrangement(a);
    const UnionProperties exact = unionProperties(spheres);
    const UnionProperties naive = naiveSumOfSpheres(spheres);
    EXPECT_GT(naive.volume / exact.volume - 1.0, 0.01) << "a = " << a;
    const double exactPerMass = exact.inertiaPerDensity(0, 0) / exact.volume;
    const double naivePerMass = naive.inertiaPerDensity(0, 0) / naive.volume;
    EXPECT_GT(std::abs(naivePerMass / exactPerMass - 1.0), 1e-3) << "a = " << a;
    EXPECT_GT(naive.inertiaPerDensity(0, 0) / exact.inertiaPerDensity(0, 0) - 1.0, 0.01) << "a = " << a;
  }
}

TEST(Grain, SmallArmsInsideTheCentralSphereGiveSphericityOne) {
  for (double a : {0.0, 0.3, 0.5}) {
    const UnionProperties p = unionProperties(arrangement(a));
    const double phi = std::cbrt(kPi) * std::pow(6 * p.volume, 2.0 / 3.0) / p.area;
    EXPECT_NEAR(phi, 1.0, kTight) << "a = " << a;
    EXPECT_NEAR(sphericityOfArmRatio(a), 1.0, 0.0);
  }
}

TEST(Grain, InertiaOfTheFamilyIsIsotropic) {
  // The arrangement has cubic symmetry, so the inertia tensor is a multiple of the identity.
  for (double a : {0.55, 0.8, 1.0, 1.2, 1.4, 1.49}) {
    const GrainShape g = makeGrainFromArmRatio(a, 0.01);
    const double mean = g.inertiaOverMass.trace() / 3.0;
    EXPECT_LT((g.inertiaOverMass - mean * Eigen::Matrix3d::Identity()).norm() / mean, 1e-6) << "a = " << a;
  }
}

TEST(Grain, VolumeIsThatOfTheEquivalentSphere) {
  for (double phi : {0.959, 0.798, 0.621, 0.494}) {
    const GrainShape g = makeGrainFromSphericity(phi, 0.01);
    EXPECT_NEAR(g.volume / (kPi * 1e-6 / 6.0), 1.0, 1e-10);
    EXPECT_NEAR(g.sphericity, phi, 1e-10);
    EXPECT_EQ(g.childCenters.size(), 15u);
  }
}

struct TableIRow {
  double phi, feretMin, feretMax;
};

TEST(Grain, TableIFeretWidthsWithinHalfAPercentOfD) {
  // Ludewig & Vandewalle 2012, Table I; widths in units of D. The tolerance 0.005 is the
  // paper's rounding (three decimals) plus the unstated arrangement (docs/physics.md).
  for (const TableIRow& row : {TableIRow{0.959, 0.965, 1.080}, TableIRow{0.798, 1.010, 1.150},
                               TableIRow{0.621, 1.065, 1.225}, TableIRow{0.494, 1.160, 1.350}}) {
    const GrainShape g = makeGrainFromSphericity(row.phi, 1.0);
    EXPECT_NEAR(g.feretMin, row.feretMin, 0.005) << "phi = " << row.phi;
    EXPECT_NEAR(g.feretMax, row.feretMax, 0.005) << "phi = " << row.phi;
  }
}

TEST(Grain, FeretSearchFindsTheKnownExtremesOfTwoSpheres) {
  // A dumbbell of two unit spheres at distance 2: max width 4 along the axis, min 2 across.
  const FeretExtremes f = feretExtremes({Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(1, 0, 0)}, {1.0, 1.0});
  EXPECT_NEAR(f.maximum, 4.0, 1e-9);
  EXPECT_NEAR(f.minimum, 2.0, 1e-9);
}

TEST(Grain, PlainSphereHasOneChild) {
  const GrainShape g = makeGrainFromSphericity(1.0, 0.01);
  EXPECT_EQ(g.childCenters.size(), 1u);
  EXPECT_DOUBLE_EQ(g.childRadii[0], 0.005);
  EXPECT_NEAR(g.inertiaOverMass(0, 0), 0.4 * 0.005 * 0.005, 1e-18);
}

TEST(Grain, UnreachableSphericityIsRejectedWithTheRange) {
  for (double phi : {1.2, 0.3, 0.0, -1.0, std::nan("")}) {
    try {
      makeGrainFromSphericity(phi, 0.01);
      FAIL() << "phi = " << phi << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("reachable range"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(makeGrainFromArmRatio(1.5, 0.01), std::invalid_argument);
  EXPECT_THROW(makeGrainFromArmRatio(0.8, -1.0), std::invalid_argument);
}

TEST(Grain, SphericityFallsMonotonicallyWithTheArmRatio) {
  double previous = 1.0;
  for (double a = 0.55; a < 1.5; a += 0.05) {
    const double phi = sphericityOfArmRatio(a);
    EXPECT_LT(phi, previous) << "a = " << a;
    previous = phi;
  }
  EXPECT_LT(minimumSphericity(), 0.494);
}

// Grains from a list of spheres (issue: extension points). Touching spheres share no volume, so
// the union's inertia is the parallel-axis sum, a closed form.
TEST(GrainFromSpheres, TouchingDimerHasTheClosedFormInertia) {
  const double r = 0.002;
  const GrainShape g = makeGrainFromSpheres({{Eigen::Vector3d(0.01, 0, 0), r}, {Eigen::Vector3d(0.01 + 2 * r, 0, 0), r}});
  // Each sphere: I = 2/5 m_s r² about its centre; about the axis x: 2 of those; about y and z
  // through the centroid, each sphere also m_s r² (its centre is r away).
  const double perMass = 0.5 * (0.4 * r * r) * 2;  // per unit of the grain's mass, m_s = m/2
  EXPECT_NEAR(g.inertiaOverMass(0, 0) / perMass, 1.0, kTight);
  EXPECT_NEAR(g.inertiaOverMass(1, 1) / (perMass + r * r), 1.0, kTight);
  EXPECT_NEAR(g.inertiaOverMass(2, 2) / (perMass + r * r), 1.0, kTight);
  EXPECT_NEAR(g.volume / (2 * 4.0 / 3.0 * kPi * r * r * r), 1.0, kTight);
  EXPECT_NEAR(g.childCenters[0].x() / -r, 1.0, kTight);  // moved to its centroid
  EXPECT_NEAR(g.feretMax / (4 * r), 1.0, 1e-9);
  EXPECT_NEAR(g.feretMin / (2 * r), 1.0, 1e-9);
  EXPECT_NEAR(g.boundingRadius / (2 * r), 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(g.armRatio));
}

TEST(GrainFromSpheres, TouchingTetrahedronHasTheClosedFormIsotropicInertia) {
  // Four spheres of radius r at the corners of a regular tetrahedron of edge 2r: each centre
  // sqrt(3/8) 2r from the centroid, and four equal points at tetrahedral positions have the
  // isotropic tensor (2/3) Σ m d²: I = 4 (2/5 m_s r²) + (2/3) 4 m_s (3/2 r²) = 5.6 m_s r².
  const double r = 1.0;
  const double a = 2 * r / std::sqrt(8.0);  // (±a, ±a, ±a) with an even number of minus signs: edge 2r
  const GrainShape g = makeGrainFromSpheres({{Eigen::Vector3d(a, a, a), r},
                                             {Eigen::Vector3d(a, -a, -a), r},
                                             {Eigen::Vector3d(-a, a, -a), r},
                                             {Eigen::Vector3d(-a, -a, a), r}});
  const double perMass = 5.6 * r * r / 4;  // m_s = m/4
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(g.inertiaOverMass(i, i) / perMass, 1.0, kTight);
    for (int j = 0; j < 3; ++j)
      if (i != j) {
        EXPECT_NEAR(g.inertiaOverMass(i, j) / perMass, 0.0, kTight);
      }
  }
  EXPECT_NEAR(g.maxChildOffset / (std::sqrt(3.0 / 8.0) * 2 * r), 1.0, 1e-12);
}

TEST(GrainFromSpheres, OverlappingDimerLosesTheLensFromItsVolume) {
  // Two spheres of radius r, centres r apart: the lens they share is 5/12 π r³ (h = r/2 caps).
  const double r = 1.0;
  const GrainShape g = makeGrainFromSpheres({{Eigen::Vector3d(0, 0, 0), r}, {Eigen::Vector3d(0, 0, r), r}});
  EXPECT_NEAR(g.volume / (2 * 4.0 / 3.0 * kPi - 5.0 / 12.0 * kPi), 1.0, kTight);
}

TEST(GrainFromSpheres, TheFamilysSpheresGiveTheFamilysGrainBitForBit) {
  const GrainShape family = makeGrainFromSphericity(0.798, 0.01);
  const GrainShape listed = makeGrainFromSpheres(arrangement(family.armRatio), 0.01);
  EXPECT_EQ(listed.childCenters, family.childCenters);
  EXPECT_EQ(listed.childRadii, family.childRadii);
  EXPECT_EQ(listed.volume, family.volume);
  EXPECT_EQ(listed.inertiaOverMass, family.inertiaOverMass);
  EXPECT_EQ(listed.sphericity, family.sphericity);
}

TEST(GrainFromSpheres, BadListsAreRefusedNamingTheSphere) {
  EXPECT_THROW(makeGrainFromSpheres({}), std::invalid_argument);
  try {
    makeGrainFromSpheres({{Eigen::Vector3d(0, 0, 0), 1.0}, {Eigen::Vector3d(0, 0, 5), 1.0}});
    FAIL() << "a union in pieces was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sphere 2 touches none"), std::string::npos) << e.what();
  }
  EXPECT_THROW(makeGrainFromSpheres({{Eigen::Vector3d(0, 0, 0), -1.0}}), std::invalid_argument);
}
