// A scene simulates only the effects it declares: what a scene leaves out is never
// constructed (the engines' counters say what they built and called), for both engines.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "contact/contact_law.hpp"
#include "engine/engine.hpp"
#include "protocol/protocol.hpp"
#include "protocol/world_builder.hpp"
#include "scene/scene.hpp"

using namespace interlock;

namespace {

// Two grains that collide obliquely; sections are added per test.
const char* kBase = R"(
[grain]
sphericity = 0.798
[[grains]]
position = [-0.0055, 0.001, 0.02]
velocity = [1.0, 0.0, 0.0]
[[grains]]
position = [0.0055, -0.001, 0.02]
velocity = [-1.0, 0.0, 0.0]
[run]
duration = 0.002
)";

// A scene made ready to run with one engine: the scene, its world, the engine and the protocol
// (which refers to the others, so they live together and do not move).
struct Simulation {
  scene::Scene scene;
  protocol::RunPlan plan;
  engine::WorldSpec world;
  std::unique_ptr<engine::Engine> engine;
  std::unique_ptr<protocol::Protocol> protocol;
};

std::unique_ptr<Simulation> simulate(const std::string& engineName, const std::string& text) {
  auto sim = std::make_unique<Simulation>();
  sim->scene = scene::parseScene(text, "effects.toml", {"run.engine=\"" + engineName + "\""});
  sim->plan = protocol::plan(sim->scene);
  sim->world = sim->plan.world;
  sim->engine = engine::makeEngine(engineName, sim->world);
  sim->protocol = std::make_unique<protocol::Protocol>(*sim->engine, sim->plan.protocol, sim->world.shape, sim->plan.dt);
  return sim;
}

engine::EngineCounters runScene(const std::string& engineName, const std::string& extra) {
  auto sim = simulate(engineName, std::string(kBase) + extra);
  const scene::Scene& s = sim->scene;
  engine::Engine* e = sim->engine.get();
  protocol::Protocol& p = *sim->protocol;
  bool driveSeen = false;
  p.setStepObserver([&](const engine::Engine& en, long) { driveSeen = driveSeen || en.counters().drive; });
  p.runFor(*s.run.duration);
  engine::EngineCounters c = e->counters();
  c.drive = driveSeen;
  return c;
}

class Effects : public ::testing::TestWithParam<std::string> {};

}  // namespace

TEST_P(Effects, NoContainerSectionBuildsNoWall) {
  EXPECT_EQ(runScene(GetParam(), "").wallObjects, 0);
  EXPECT_EQ(runScene(GetParam(), "[container]\nradius = 0.05\n").wallObjects, 2);
  EXPECT_EQ(runScene(GetParam(), "[container]\nradius = 0.05\nlid_z = 0.1\n").wallObjects, 3);
}

TEST_P(Effects, NoGravitySectionBuildsNoGravity) {
  EXPECT_FALSE(runScene(GetParam(), "").gravity);
  EXPECT_TRUE(runScene(GetParam(), "[gravity]\n").gravity);
}

// Gravity judged where it acts, on the motion: a lone grain without a [gravity] section keeps
// exactly zero velocity; with one it falls at g (v_z = -g t; the leapfrog is exact for a
// constant force, so the tolerance is rounding).
TEST_P(Effects, GravityActsOnlyWhenTheSceneHasIt) {
  const char* lone = "[grain]\nsphericity = 0.798\n[[grains]]\nposition = [0.0, 0.0, 0.5]\n[run]\nduration = 0.01\n";
  for (bool withGravity : {false, true}) {
    auto sim = simulate(GetParam(), std::string(lone) + (withGravity ? "[gravity]\n" : ""));
    const engine::Engine* e = sim->engine.get();
    sim->protocol->runFor(*sim->scene.run.duration);
    const double vz = e->grain(0).velocity.z();
    if (withGravity) {
      EXPECT_NEAR(vz / (-9.81 * e->time()), 1.0, 1e-9);
    } else {
      EXPECT_EQ(e->grain(0).velocity.norm(), 0.0);
    }
  }
}

TEST_P(Effects, NoFrictionSectionNeverCallsTheTangentialKernel) {
  const engine::EngineCounters without = runScene(GetParam(), "");
  ASSERT_GT(without.normalKernelCalls, 0) << "the grains must collide for this test to mean anything";
  EXPECT_EQ(without.tangentialKernelCalls, 0);
  const engine::EngineCounters with = runScene(GetParam(), "[friction]\n");
  EXPECT_EQ(with.tangentialKernelCalls, with.normalKernelCalls);
}

// A filled pile relaxed without a [tapping] section never has a driver attached; the positive
// control taps the same pile once and must see one (so the observer can see a driver at all).
TEST_P(Effects, NoTappingSectionAttachesNoDriver) {
  const char* pile = "[grain]\nsphericity = 0.798\n[fill]\ncount = 8\n[container]\nradius = 0.02\n[gravity]\n"
                     "[relax]\nkinetic_energy = 1e-6\nmax_speed = 0.05\nmin_duration = 0.01\nmax_time = 0.2\n";
  for (bool tapping : {false, true}) {
    auto sim = simulate(GetParam(), std::string(pile) + (tapping ? "[tapping]\ntaps = 1\n" : ""));
    protocol::Protocol& p = *sim->protocol;
    bool driveSeen = false;
    p.setStepObserver([&](const engine::Engine& en, long) { driveSeen = driveSeen || en.counters().drive; });
    p.relax();
    if (tapping) p.tap();
    EXPECT_EQ(driveSeen, tapping) << (tapping ? "a tap must attach the driver" : "no [tapping]: no driver");
  }
}

// The tap's kinematics (paper: z = A sin ωt for one period, Γ = Aω²/g): a sphere resting on the
// floor at Γ = 2, f = 25 Hz. The container offset is A at T/4 and back at 0 after the period.
// The sphere leaves the floor for good when the floor's deceleration exceeds g, at
// sin ωt = 1/Γ (t = T/12). (The sine starts with the velocity A ω: the floor first knocks the
// sphere up; with ε = 0.01 it falls back within 0.3 ms and rides the floor, so the lift-off
// measured is the last one before T/2.) The contact releases within a fraction of its contact
// time t_c (88 µs); the tolerance 2 t_c is half the shift a Γ of 2.2 would cause (0.33 ms), and
// a wrong A fails the offset check (1e-3; the sampled phase is within a step of T/4).
TEST_P(Effects, TapMovesTheContainerAsTheSineAndTheGrainLeavesTheFloorAt1OverGamma) {
  const char* floor = "[grain]\nsphericity = 1.0\n[fill]\ncount = 1\n"
                      "[container]\nradius = 0.02\n[gravity]\n[contact]\nrestitution = 0.01\n"
                      "[tapping]\ntaps = 1\ngamma = 2.0\nfrequency = 25.0\n"
                      "[relax]\nkinetic_energy = 1e-12\nmax_speed = 1e-4\nmin_duration = 0.02\nmax_time = 1.0\n";
  auto sim = simulate(GetParam(), floor);
  const engine::WorldSpec& w = sim->world;
  engine::Engine* e = sim->engine.get();
  protocol::Protocol& p = *sim->protocol;
  ASSERT_TRUE(p.relax().reachedRest);  // the sphere falls and settles on the floor
  const double omega = 2 * M_PI * 25.0, period = 1.0 / 25.0, amplitude = 2.0 * 9.81 / (omega * omega);
  const double t0 = e->time();
  double offsetAtQuarter = 0.0, bestQuarter = 1.0, liftOff = -1.0, offsetAtEnd = 1.0;
  bool wasOnFloor = true;
  p.setStepObserver([&](const engine::Engine& en, long) {
    const double phase = en.time() - t0;
    if (std::abs(phase - period / 4) < bestQuarter) {
      bestQuarter = std::abs(phase - period / 4);
      offsetAtQuarter = en.containerPose().offset;
    }
    bool onFloor = false;
    e->refreshContacts();  // `en` is this engine
    en.forEachContact([&](const engine::ContactRecord& c) { onFloor = onFloor || c.grainB == engine::kFloor; });
    if (wasOnFloor && !onFloor && phase > 0.0 && phase < period / 2) liftOff = phase;
    wasOnFloor = onFloor;
    if (phase <= period + 1e-9) offsetAtEnd = en.containerPose().offset;
  });
  p.tap();
  const double dt = p.dt();
  const double tc = contact::contactTime(e->grainMass(), w.law);
  EXPECT_NEAR(offsetAtQuarter / amplitude, 1.0, 1e-3) << "A = Γ g/ω² = " << amplitude << " m";
  EXPECT_NEAR(liftOff, std::asin(1.0 / 2.0) / omega, 2 * tc) << "lift-off at sin ωt = 1/Γ";
  // The last driven step ends within a step of the period; then the driver is removed.
  // The last driven step is within 1.5 steps of the period (a whole number of steps; Bullet
  // places the container at the start of a step, the DEM at its end); then the driver is removed.
  EXPECT_LT(std::abs(offsetAtEnd), 2.0 * amplitude * omega * dt) << "the container is back after one period";
  EXPECT_EQ(e->containerPose().offset, 0.0);
  EXPECT_EQ(e->containerPose().velocity, 0.0);
}

INSTANTIATE_TEST_SUITE_P(AllEngines, Effects, ::testing::ValuesIn(engine::engineNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
