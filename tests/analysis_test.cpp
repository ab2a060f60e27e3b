// Tier 1: the observables on constructed configurations with known answers (issue: measurements).
#include <gtest/gtest.h>

#include <random>

#include "analysis/coordination.hpp"
#include "analysis/observables.hpp"
#include "analysis/registry.hpp"

using namespace interlock;
using engine::GrainState;
using engine::Vec3;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A simple cubic lattice of spheres (diameter D, spacing D) filling a cylinder, `layers` high.
std::vector<GrainState> cubicLattice(double radius, double d, int layers) {
  std::vector<GrainState> grains;
  const int n = static_cast<int>(radius / d) + 1;
  for (int k = 0; k < layers; ++k)
    for (int i = -n; i <= n; ++i)
      for (int j = -n; j <= n; ++j) {
        const Vec3 p((i + 0.5) * d, (j + 0.5) * d, (k + 0.5) * d);
        if (std::hypot(p.x(), p.y()) + 0.5 * d > radius) continue;
        GrainState g;
        g.position = p;
        grains.push_back(g);
      }
  return grains;
}

}  // namespace

TEST(Analysis, BulkPackingFractionOfACubicLatticeIsPiOverSix) {
  // η = π/6 exactly for the infinite lattice; the core region (R = 8 cm, 6 cm high) is not
  // aligned with the cells, which biases the estimate by well under 0.5%; the sampling error
  // of 200k Halton points is about 0.001.
  const geometry::GrainShape sphere = geometry::makeGrainFromSphericity(1.0, 0.01);
  const engine::ContainerSpec container{0.1, 0.0, std::nullopt};
  const auto grains = cubicLattice(0.1, 0.01, 10);
  const auto bulk = analysis::bulkPackingFraction(sphere, grains, container, 0.1);
  EXPECT_NEAR(bulk.eta, kPi / 6, 0.005);
  EXPECT_NEAR(bulk.standardError, std::sqrt(kPi / 6 * (1 - kPi / 6) / 200000), 1e-4);
}

TEST(Analysis, PackingFractionOfALatticeColumn) {
  // N V / (π R² H): with L = 10 layers the apparent height L D is recovered up to where the
  // half-bulk threshold cuts the top layer (0.09 D below its top for spheres), 1% of L D.
  const geometry::GrainShape sphere = geometry::makeGrainFromSphericity(1.0, 0.01);
  const engine::ContainerSpec container{0.05, 0.0, std::nullopt};
  const auto grains = cubicLattice(0.05, 0.01, 10);
  const auto p = analysis::packingFraction(sphere, grains, container);
  const double expected = grains.size() * sphere.volume / (kPi * 0.05 * 0.05 * 0.1);
  EXPECT_NEAR(p.eta / expected, 1.0, 0.015);
  EXPECT_NEAR(p.surfaceHeight, 0.1, 0.0015);
}

// The registry's eta_profile (issue: extension points): a cubic lattice of spheres, layers one
// D apart, puts the same volume in every slice one D thick: each layer's N_layer V over the slice
// volume π R² D, exactly (the slices are aligned with the layers; the spheres lie whole in one
// each). Ten layers and a surface at 10 D (PackingFractionOfALatticeColumn): ten slices.
TEST(Analysis, EtaProfileOfALatticeIsEachLayersVolumeOverItsSlice) {
  const geometry::GrainShape sphere = geometry::makeGrainFromSphericity(1.0, 0.01);
  const engine::ContainerSpec container{0.05, 0.0, std::nullopt};
  const auto grains = cubicLattice(0.05, 0.01, 10);
  analysis::RestState::Inputs in;
  in.shape = &sphere;
  in.container = &container;
  in.grains = &grains;
  analysis::RestState state(in);
  const analysis::Measured m = analysis::measureObservables({"eta_profile"}, state);
  ASSERT_EQ(m.profiles.count("eta_profile"), 1u);
  const std::vector<double>& profile = m.profiles.at("eta_profile");
  ASSERT_EQ(profile.size(), 10u);
  const double layer = static_cast<double>(grains.size()) / 10 * sphere.volume / (kPi * 0.05 * 0.05 * 0.01);
  for (double phi : profile) EXPECT_NEAR(phi / layer, 1.0, 1e-9);
  EXPECT_TRUE(m.columns.empty());  // only what was asked for
  // The table knows its unit for the run file, and the scene accepts its name.
  EXPECT_EQ(analysis::observedUnit("eta_profile"), std::optional<std::string>("1"));
}

TEST(Analysis, LoneGrainOnTopDoesNotMoveTheSurface) {
  const geometry::GrainShape sphere = geometry::makeGrainFromSphericity(1.0, 0.01);
  const engine::ContainerSpec container{0.05, 0.0, std::nullopt};
  auto grains = cubicLattice(0.05, 0.01, 10);
  const double before = analysis::packingFraction(sphere, grains, container).surfaceHeight;
  GrainState lone;
  lone.position = Vec3(0.0, 0.0, 0.105);
  grains.push_back(lone);
  // The median grain height may shift by half a rank; demand 1e-3 D.
  EXPECT_NEAR(analysis::packingFraction(sphere, grains, container).surfaceHeight, before, 1e-5);
}

TEST(Analysis, TwoGrainsTouchingAtKChildPairsGiveZOneAndCK) {
  // Grains 0 and 1 touch at 3 child pairs, grain 1 also touches the floor: Z = 1, C = 3 for
  // both (means over 2 grains), wall contacts reported separately.
  std::vector<engine::ContactRecord> contacts;
  for (int k = 0; k < 3; ++k) {
    engine::ContactRecord c;
    c.grainA = 0;
    c.grainB = 1;
    c.childA = k;
    c.childB = k + 1;
    contacts.push_back(c);
  }
  engine::ContactRecord wall;
  wall.grainA = 1;
  wall.grainB = engine::kFloor;
  contacts.push_back(wall);
  const auto c = analysis::coordination(2, contacts);
  EXPECT_DOUBLE_EQ(c.meanZ, 1.0);
  EXPECT_DOUBLE_EQ(c.meanC, 3.0);
  EXPECT_DOUBLE_EQ(c.meanWallContacts, 0.5);
  EXPECT_DOUBLE_EQ(c.rattlerFraction, 0.0);
  EXPECT_DOUBLE_EQ(analysis::coordination(4, contacts).rattlerFraction, 0.5);
}

TEST(Analysis, TwoGrainsAtTheirArmTipsTouchOnce) {
  // φ = 0.494 grains side by side along x, arm tips overlapping by 0.1 R: only the +x arm of
  // one and the −x arm of the other touch (the diagonal arms are 0.74 D apart).
  const geometry::GrainShape g = geometry::makeGrainFromSphericity(0.494, 0.01);
  GrainState a, b;
  b.position = Vec3(2 * g.armRatio * g.centralRadius + 0.9 * g.centralRadius, 0, 0);
  const auto contacts = analysis::bruteForceContacts(g, {a, b});
  ASSERT_EQ(contacts.size(), 1u);
  EXPECT_NEAR(contacts[0].overlap, 0.1 * g.centralRadius, 1e-12);
  const auto c = analysis::coordination(2, contacts);
  EXPECT_DOUBLE_EQ(c.meanZ, 1.0);
  EXPECT_DOUBLE_EQ(c.meanC, 1.0);
}

TEST(Analysis, KnownRotationGivesKnownAngle) {
  for (double angle : {1e-6, 0.01, 0.3, 2.0, 3.1}) {
    const engine::Quat q0(Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()));
    const engine::Quat q1 = q0 * engine::Quat(Eigen::AngleAxisd(angle, Vec3(0, 1, 1).normalized()));
    EXPECT_NEAR(analysis::rotationAngle(q0, q1), angle, 1e-12) << angle;
    // The paper's eq. (6) from the body axes n, t, s gives the same angle (away from 0, where
    // acos loses precision).
    if (angle > 0.01) {
      const Eigen::Matrix3d r0 = q0.toRotationMatrix(), r1 = q1.toRotationMatrix();
      double sum = 0;
      for (int k = 0; k < 3; ++k) sum += r0.col(k).dot(r1.col(k));
      EXPECT_NEAR(std::acos(0.5 * sum - 0.5), angle, 1e-7);
    }
  }
  std::vector<GrainState> before(2), after(2);
  after[1].orientation = engine::Quat(Eigen::AngleAxisd(0.4, Vec3::UnitZ()));
  EXPECT_NEAR(analysis::rotationalMobility(before, after), 0.2, 1e-14);
}

TEST(Analysis, ExponentialSamplesGiveBackLambda) {
  // The MLE 1/mean has standard error λ/√n: 2/√1e5 = 0.0063; demand 3σ.
  std::mt19937_64 rng(3);
  std::exponential_distribution<double> draw(2.0);
  std::vector<double> samples(100000);
  for (double& s : samples) s = draw(rng);
  EXPECT_NEAR(analysis::exponentialRate(samples), 2.0, 3 * 2.0 / std::sqrt(1e5));
}

TEST(Analysis, SyntheticCompactionCurveGivesBackEtaInfinityAndTau) {
  auto curve = [](double t) { return 0.6 - (0.6 - 0.5) / (1.0 + std::log(1.0 + t / 5.0)); };
  std::vector<double> exact(501), noisy(501);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 1e-4);
  for (int t = 0; t <= 500; ++t) {
    exact[t] = curve(t);
    noisy[t] = curve(t) + (t == 0 ? 0.0 : noise(rng));
  }
  const auto fit = analysis::fitCompaction(exact);
  ASSERT_TRUE(fit.converged) << fit.message;
  EXPECT_NEAR(fit.etaInfinity, 0.6, 1e-7);
  EXPECT_NEAR(fit.tau, 5.0, 1e-5);
  const auto fitNoisy = analysis::fitCompaction(noisy);
  ASSERT_TRUE(fitNoisy.converged) << fitNoisy.message;
  EXPECT_NEAR(fitNoisy.etaInfinity, 0.6, 4 * fitNoisy.etaInfinityError);
  EXPECT_NEAR(fitNoisy.tau, 5.0, 4 * fitNoisy.tauError);
  EXPECT_LT(fitNoisy.tauError, 0.5);
  EXPECT_FALSE(analysis::fitCompaction({0.5, 0.51}).converged);
}
