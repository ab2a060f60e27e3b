// Hard cases (issue: numerical stability), for both engines. Each asserts: no NaN or Inf; no
// grain outside the container; a bounded maximum overlap (below 5% of the small-sphere radius
// unless the case is about overlap); total energy never above its start plus the work done by
// the container.
#include <gtest/gtest.h>

#include <memory>

#include "engine/engine.hpp"
#include "protocol/protocol.hpp"
#include "protocol/world_builder.hpp"
#include "scene/scene.hpp"

using namespace interlock;

namespace {

struct Case {
  scene::Scene scene;
  protocol::RunPlan plan;
  engine::WorldSpec world;
  std::unique_ptr<engine::Engine> engine;
  std::unique_ptr<protocol::Protocol> protocol;
  double smallRadius = 0.0;
  // Monitors, updated after every step.
  double maxOverlap = 0.0;
  double energy0 = 0.0, kinetic0 = 0.0, work = 0.0, worstExcess = 0.0;  // kinetic0: kinetic + elastic at the start
  bool outside = false;
  std::string outsideWhat;
};

// Total energy: kinetic + gravitational + elastic (½ k δ² of every contact) (unit: J).
double totalEnergy(const Case& c) {
  engine::Engine& e = *c.engine;
  e.refreshContacts();
  const protocol::KineticState k = protocol::kineticState(e, c.world.shape);
  double energy = k.energyPerGrain * static_cast<double>(e.grainCount());
  const double g = c.scene.gravity ? c.scene.gravity->acceleration : 0.0;
  for (std::size_t i = 0; i < e.grainCount(); ++i) energy += e.grainMass() * g * e.grain(i).position.z();
  e.forEachContact([&](const engine::ContactRecord& r) { energy += 0.5 * c.world.law.normalStiffness * r.overlap * r.overlap; });
  return energy;
}

std::unique_ptr<Case> makeCase(const std::string& engineName, const std::string& text, double dt = 0.0,
                               std::vector<std::string> overrides = {}) {
  auto c = std::make_unique<Case>();
  overrides.push_back("run.engine=\"" + engineName + "\"");
  c->scene = scene::parseScene(text, "hard-case.toml", overrides);
  c->plan = protocol::plan(c->scene);
  c->world = c->plan.world;
  c->engine = engine::makeEngine(engineName, c->world);
  c->protocol = std::make_unique<protocol::Protocol>(*c->engine, c->plan.protocol, c->world.shape,
                                                     dt > 0.0 ? dt : c->plan.dt);
  c->smallRadius = *std::min_element(c->world.shape.childRadii.begin(), c->world.shape.childRadii.end());
  Case* raw = c.get();
  raw->energy0 = totalEnergy(*raw);
  raw->kinetic0 = protocol::kineticState(*raw->engine, raw->world.shape).energyPerGrain *
                  static_cast<double>(raw->engine->grainCount());
  raw->engine->refreshContacts();
  raw->engine->forEachContact(
      [&](const engine::ContactRecord& r) { raw->kinetic0 += 0.5 * raw->world.law.normalStiffness * r.overlap * r.overlap; });
  raw->protocol->setStepObserver([raw](const engine::Engine& e, long) {
    raw->maxOverlap = std::max(raw->maxOverlap, e.deepestContact().overlap);
    // Work done by the container on the grains: Σ F_on_grain · v_wall dt over wall contacts.
    const double vWall = e.containerPose().velocity;
    double power = 0.0;
    if (vWall != 0.0) {
      raw->engine->refreshContacts();  // the observer's `e` is this engine
      e.forEachContact([&](const engine::ContactRecord& r) {
        if (r.grainB < 0) power += (r.normalForce * r.normal + r.tangentialForce).z() * vWall;
      });
    }
    raw->work += power * raw->protocol->dt();
    if (raw->protocol->steps() % 50 == 0) {
      raw->worstExcess = std::max(raw->worstExcess, totalEnergy(*raw) - raw->energy0 - raw->work);
      if (raw->world.container) {
        for (std::size_t i = 0; i < e.grainCount() && !raw->outside; ++i) {
          const engine::GrainState s = e.grain(i);
          const Eigen::Matrix3d rot = s.orientation.toRotationMatrix();
          for (const auto& child : raw->world.shape.childCenters) {
            const engine::Vec3 p = s.position + rot * child;
            if (std::hypot(p.x(), p.y()) > raw->world.container->radius ||
                p.z() < raw->world.container->floorZ + e.containerPose().offset) {
              raw->outside = true;
              raw->outsideWhat = "grain " + std::to_string(i) + " at t = " + std::to_string(e.time());
            }
          }
        }
      }
    }
  });
  return c;
}

void expectHealthy(const Case& c, double overlapBound, double energyBound) {
  const protocol::KineticState k = protocol::kineticState(*c.engine, c.world.shape);  // throws on NaN
  EXPECT_TRUE(std::isfinite(k.energyPerGrain));
  EXPECT_FALSE(c.outside) << c.outsideWhat;
  EXPECT_LT(c.maxOverlap, overlapBound * c.smallRadius) << "max overlap / r_small = " << c.maxOverlap / c.smallRadius;
  EXPECT_LE(c.worstExcess, energyBound) << "energy exceeded start + container work by " << c.worstExcess << " J";
  std::printf("  max overlap %.4f r_small, energy excess %.3e J (bound %.3e J; E0 %.3e J, container work %.3e J)\n",
              c.maxOverlap / c.smallRadius, c.worstExcess, energyBound, c.energy0, c.work);
}

// The law only dissipates, so E - E0 - W (container work W) must stay <= 0 but for the
// integrator's own energy error. For a contact stepped by leapfrog the energy sampled at whole
// steps exceeds the conserved (shadow) energy by at most (ω dt)²/4 of the energy in the
// oscillation, ω = √(k_n/m_min) the stiffest contact. That energy is at most what flows through
// the contacts: the kinetic and elastic energy at the start plus the container's work plus, for a pile,
// the potential energy of every grain falling one diameter (the scale of every fall and
// rebound in these scenes, N m g D). The tolerance is that bound.
double energyTolerance(const Case& c) {
  const engine::Engine& e = *c.engine;
  const double omegaDt = std::sqrt(c.world.law.normalStiffness / engine::smallestPairMass(c.world)) * c.protocol->dt();
  const double g = c.scene.gravity ? c.scene.gravity->acceleration : 0.0;
  const double flowing = c.kinetic0 + std::abs(c.work) + static_cast<double>(e.grainCount()) * e.grainMass() * g * c.world.shape.diameter;
  return 0.25 * omegaDt * omegaDt * flowing;
}


const char* kPile = R"(
[grain]
sphericity = %PHI%
[fill]
count = %N%
clearance = 0.02
[container]
radius = 0.025
[gravity]
[friction]
[relax]
kinetic_energy = 1e-6
max_speed = 0.05
min_duration = 0.01
max_time = 0.4
)";

std::string pile(double phi, int n, const std::string& extra = "") {
  std::string s = kPile;
  s.replace(s.find("%PHI%"), 5, std::to_string(phi));
  s.replace(s.find("%N%"), 3, std::to_string(n));
  return s + extra;
}

class HardCases : public ::testing::TestWithParam<std::string> {};

}  // namespace

TEST_P(HardCases, MostInterlockedShapePackedAndTapped) {
  // At the default dt = t_c/20 and the paper's rest criterion: the fill and every tap must end
  // at rest (with the explicit tangential law this shape needed about t_c/60).
  auto c = makeCase(GetParam(), pile(0.494, 60, "[tapping]\ntaps = 2\n"), 0.0,
                    {"relax.kinetic_energy=1e-8", "relax.max_speed=0.01", "relax.min_duration=0.02", "relax.max_time=2.0"});
  EXPECT_TRUE(c->protocol->relax().reachedRest) << "the fill";
  EXPECT_TRUE(c->protocol->tap().reachedRest) << "tap 1";
  EXPECT_TRUE(c->protocol->tap().reachedRest) << "tap 2";
  expectHealthy(*c, 0.05, energyTolerance(*c));
}

TEST_P(HardCases, InitialOverlapsAreResolvedWithoutAnExplosion) {
  // Ten grains in a row, arm tips overlapping by 20-40% of the small radius (no gravity).
  const geometry::GrainShape g = geometry::makeGrainFromSphericity(0.798, 0.01);
  std::string text = "[grain]\nsphericity = 0.798\n[run]\nduration = 0.01\n";
  double x = 0.0;
  for (int i = 0; i < 10; ++i) {
    text += "[[grains]]\nposition = [" + std::to_string(x) + ", 0.0, 0.0]\n";
    const double overlap = (0.2 + 0.2 * (i % 3) / 2.0) * g.smallRadius;
    x += 2 * g.armRatio * g.centralRadius + 2 * g.smallRadius - overlap;
  }
  auto c = makeCase(GetParam(), text);
  EXPECT_GT(c->engine->deepestContact().overlap, 0.19 * c->smallRadius);
  const long quenched = c->protocol->resolveInitialOverlaps();
  EXPECT_GT(quenched, 0);
  EXPECT_LT(quenched, 50000);
  std::printf("  %ld overdamped steps\n", quenched);
  c->maxOverlap = 0.0;
  c->energy0 = totalEnergy(*c);
  c->protocol->runFor(0.01);
  // No explosion: what is left moves at well under 1 cm/s (an explosion would be ~20 m/s).
  EXPECT_LT(protocol::kineticState(*c->engine, c->world.shape).maxSpeed, 0.01);
  expectHealthy(*c, 0.05, energyTolerance(*c));
}

TEST_P(HardCases, TenMetresPerSecondIntoTheFloorAndTheWallDoesNotTunnel) {
  // The case is about overlap: the peak overlap of a 10 m/s impact at k_n = 1e6 N/m is about
  // v sqrt(m/k) = 0.36 mm = 19% of r_small, so the bound here is 30%.
  const char* text = R"(
[grain]
sphericity = 0.621
[container]
radius = 0.03
[[grains]]
position = [0.0, 0.0, 0.0075]
velocity = [0.0, 0.0, -10.0]
[[grains]]
position = [0.02, 0.0, 0.02]
velocity = [10.0, 0.0, 0.0]
[run]
duration = 0.004
)";
  auto c = makeCase(GetParam(), text);
  c->protocol->runFor(0.004);
  EXPECT_GT(c->engine->grain(0).velocity.z(), 0.0) << "the grain bounced off the floor";
  EXPECT_LT(c->engine->grain(1).velocity.x(), 0.0) << "the grain bounced off the wall";
  expectHealthy(*c, 0.30, energyTolerance(*c));
}

TEST_P(HardCases, StrongTapsAndTheSuddenStop) {
  auto c = makeCase(GetParam(), pile(0.798, 60, "[tapping]\ntaps = 1\ngamma = 10.0\n"));
  c->protocol->relax();
  c->protocol->tap();
  expectHealthy(*c, 0.05, energyTolerance(*c));
}

// The explicit viscous tangential law had a limit of its own, k_t dt / m_min < 1, which soft
// contacts crossed at dt = t_c/20 (k_n = 1e4 N/m: k_t dt/m_min = 2.0) and a pile never came to
// rest there; such scenes were refused. The implicit law (contact::tangentialForce) has no
// such limit: the scene is accepted at t_c/20 and its pile must come to rest.
TEST_P(HardCases, SoftContactsBeyondTheExplicitTangentialLimitComeToRest) {
  auto c = makeCase(GetParam(), pile(0.798, 30, "[contact]\nnormal_stiffness = 1e4\n"), 0.0,
                    {"relax.kinetic_energy=1e-8", "relax.max_speed=0.01", "relax.min_duration=0.02", "relax.max_time=2.0"});
  const double explicitLimit = engine::smallestPairMass(c->world) / c->world.law.tangentialDamping;
  ASSERT_GT(c->protocol->dt(), 1.5 * explicitLimit) << "the case must lie beyond the old limit";
  const protocol::RelaxResult r = c->protocol->relax();
  EXPECT_TRUE(r.reachedRest) << "relaxation stopped at max_time after " << r.duration << " s";
  expectHealthy(*c, 0.5, energyTolerance(*c));
}

TEST_P(HardCases, TimeStepBelowTheLimitIsStableAboveItStopsWithAMessage) {
  // The single-contact limit of the explicit scheme is 2 sqrt(m_min/k_n).
  auto settle = makeCase(GetParam(), pile(0.798, 30));
  settle->protocol->relax();
  std::vector<engine::GrainState> rest;
  for (std::size_t i = 0; i < settle->engine->grainCount(); ++i) rest.push_back(settle->engine->grain(i));
  const double tc = engine::criticalContactTime(settle->world);
  const double lnE = std::log(settle->world.law.restitution);
  const double limit = 2.0 * tc / std::sqrt(lnE * lnE + M_PI * M_PI);
  for (double factor : {0.5, 1.5}) {
    auto c = makeCase(GetParam(), pile(0.798, 30), factor * limit);
    c->engine->setGrains(rest);
    if (factor < 1.0) {
      EXPECT_NO_THROW(c->protocol->runFor(3000 * factor * limit));
    } else {
      try {
        c->protocol->runFor(3000 * factor * limit);
        ADD_FAILURE() << "dt = " << factor << " x the limit ran without being stopped";
      } catch (const protocol::InstabilityError& e) {
        const std::string message = e.what();
        EXPECT_NE(message.find("numerical instability at step"), std::string::npos) << message;
        EXPECT_NE(message.find("grain"), std::string::npos) << message;
      }
    }
  }
}

TEST_P(HardCases, PileAtRestForTwoSecondsOnlyCreeps) {
  // The viscous tangential law has neither static friction nor rolling resistance, so a pile
  // "at rest" by the relaxation criterion (every material point below 1 cm/s) still creeps,
  // steadily and slowly (measured: about 2 mm/s at the surface of this pile, docs/physics.md).
  // What must not happen is an acceleration: no grain may move farther than its creep speed at
  // the start sustains over 2 s (with 1 mm/s of slack), and the energy must not grow.
  // At the default dt = t_c/20, where the explicit tangential law made rest unstable.
  auto c = makeCase(GetParam(), pile(0.798, 30), 0.0,
                    {"relax.kinetic_energy=1e-8", "relax.max_speed=0.01", "relax.min_duration=0.02", "relax.max_time=2.0"});
  ASSERT_TRUE(c->protocol->relax().reachedRest);
  std::vector<engine::Vec3> before;
  for (std::size_t i = 0; i < c->engine->grainCount(); ++i) before.push_back(c->engine->grain(i).position);
  const double creep = protocol::kineticState(*c->engine, c->world.shape).maxSpeed;
  c->energy0 = totalEnergy(*c);
  c->maxOverlap = 0.0;
  c->protocol->runFor(2.0);
  double drift = 0.0;
  for (std::size_t i = 0; i < before.size(); ++i) drift = std::max(drift, (c->engine->grain(i).position - before[i]).norm());
  std::printf("  creep speed at the start %.3e m/s; largest displacement in 2 s %.3e m\n", creep, drift);
  EXPECT_LT(drift, 2.0 * (creep + 1e-3));
  EXPECT_LT(totalEnergy(*c), c->energy0) << "a pile at rest must only lose energy";
  expectHealthy(*c, 0.05, 1e-7);
}

TEST_P(HardCases, ExtremeStiffnessWithItsTimeStep) {
  auto c = makeCase(GetParam(), pile(0.798, 30, "[contact]\nnormal_stiffness = 1e8\n"), 0.0, {"relax.max_time=0.1"});
  EXPECT_LT(c->protocol->dt(), 1e-6);
  c->protocol->relax();
  expectHealthy(*c, 0.05, energyTolerance(*c));
}

INSTANTIATE_TEST_SUITE_P(AllEngines, HardCases, ::testing::Values("dem", "bullet"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
