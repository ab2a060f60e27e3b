// A scene simulates only the effects it declares: what a scene leaves out is never
// constructed (the engines' counters say what they built and called), for both engines.
#include <gtest/gtest.h>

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

engine::EngineCounters runScene(const std::string& engineName, const std::string& extra) {
  const scene::Scene s = scene::parseScene(std::string(kBase) + extra, "effects.toml", {"run.engine=\"" + engineName + "\""});
  const engine::WorldSpec w = protocol::buildWorld(s);
  auto e = engine::makeEngine(engineName, w);
  protocol::Protocol p(*e, s, w, protocol::timeStep(s, w));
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

TEST_P(Effects, NoFrictionSectionNeverCallsTheTangentialKernel) {
  const engine::EngineCounters without = runScene(GetParam(), "");
  ASSERT_GT(without.normalKernelCalls, 0) << "the grains must collide for this test to mean anything";
  EXPECT_EQ(without.tangentialKernelCalls, 0);
  const engine::EngineCounters with = runScene(GetParam(), "[friction]\n");
  EXPECT_EQ(with.tangentialKernelCalls, with.normalKernelCalls);
}

TEST_P(Effects, NoTappingSectionAttachesNoDriver) {
  EXPECT_FALSE(runScene(GetParam(), "[container]\nradius = 0.05\n").drive);
}

INSTANTIATE_TEST_SUITE_P(AllEngines, Effects, ::testing::ValuesIn(engine::engineNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
