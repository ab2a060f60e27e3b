// Scene parsing: every malformed file under tests/scenes/bad is rejected with the message its
// first line expects ("# expect: ..."), naming file:line and the key; good scenes parse.
#include <gtest/gtest.h>

#include "protocol/world_builder.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "scene/scene.hpp"

using namespace interlock::scene;
namespace fs = std::filesystem;

namespace {
const fs::path kSceneDir = INTERLOCK_TEST_SCENES;

std::vector<fs::path> badScenes() {
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(kSceneDir / "bad")) files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}
}  // namespace

TEST(Scene, EveryMalformedSceneIsRejectedWithItsExpectedMessage) {
  const auto files = badScenes();
  ASSERT_GE(files.size(), 15u);
  for (const fs::path& file : files) {
    std::ifstream in(file);
    std::string first;
    std::getline(in, first);
    ASSERT_EQ(first.rfind("# expect: ", 0), 0u) << file << " has no '# expect:' line";
    const std::string expected = first.substr(10);
    // Relative name so that messages read "bad/x.toml:3: ..." on every machine.
    const std::string name = "bad/" + file.filename().string();
    std::stringstream text;
    text << std::ifstream(file).rdbuf();
    try {
      // The scene, then the world built from it (where a grain placed through a wall is found).
      interlock::protocol::buildWorld(parseScene(text.str(), name));
      ADD_FAILURE() << file << " was accepted";
    } catch (const SceneError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos)
          << file << "\n  message:  " << e.what() << "\n  expected: " << expected;
    }
  }
}

TEST(Scene, DefaultsAreThePapersValues) {
  const Scene s = parseScene("[fill]\n[tapping]\n[friction]\n[gravity]\n[container]\n", "defaults.toml");
  EXPECT_EQ(s.fill->count, 1000);
  EXPECT_EQ(s.tapping->taps, 500);
  EXPECT_DOUBLE_EQ(s.tapping->gamma, 4.0);
  EXPECT_DOUBLE_EQ(s.tapping->frequency, 25.0);
  EXPECT_DOUBLE_EQ(s.contact.normalStiffness, 1e6);
  EXPECT_DOUBLE_EQ(s.contact.restitution, 0.25);
  EXPECT_DOUBLE_EQ(s.contact.friction, 0.4);
  EXPECT_DOUBLE_EQ(*s.grain.sphericity, 0.798);
  EXPECT_DOUBLE_EQ(s.gravity->acceleration, 9.81);
}

TEST(Scene, AbsentSectionsAreAbsentEffects) {
  const Scene s = parseScene("[[grains]]\nposition = [0, 0, 0]\n[run]\nduration = 0.01\n", "bare.toml");
  EXPECT_FALSE(s.container);
  EXPECT_FALSE(s.gravity);
  EXPECT_FALSE(s.friction);
  EXPECT_FALSE(s.tapping);
  EXPECT_TRUE(s.effects().empty());
}

TEST(Scene, SetOverridesAreCheckedLikeTheFile) {
  const Scene s = parseScene("[fill]\n[grain]\nsphericity = 0.9\n", "x.toml", {"grain.sphericity=0.494", "fill.count=200"});
  EXPECT_DOUBLE_EQ(*s.grain.sphericity, 0.494);
  EXPECT_EQ(s.fill->count, 200);
  // The recorded text is the effective scene: parsing it again gives the overridden values.
  const Scene again = parseScene(s.text, "recorded.toml");
  EXPECT_DOUBLE_EQ(*again.grain.sphericity, 0.494);
  EXPECT_EQ(again.fill->count, 200);
  try {
    parseScene("[fill]\n", "x.toml", {"grain.sphericty=0.5"});
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("--set grain.sphericty=0.5:1: [grain] unknown key 'sphericty'"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(parseScene("[fill]\n", "x.toml", {"grain.sphericity=abc"}), SceneError);
  EXPECT_THROW(parseScene("[fill]\n", "x.toml", {"nodot=1"}), SceneError);
  EXPECT_THROW(parseScene("[fill]\n", "x.toml", {"grian.sphericity=0.5"}), SceneError);
}

// --set section={...} replaces the whole section: a key the file gives is gone (the viscous law's
// k_t under the spring), the new section is checked like the file, a non-table is refused.
TEST(Scene, ASetCanReplaceAWholeSection) {
  const std::string text = "[fill]\n[friction]\ntangential_damping = 20.0\n";
  EXPECT_THROW(parseScene(text, "s.toml", {"friction.model=\"spring\""}), SceneError);  // k_t stays: refused
  const Scene s = parseScene(text, "s.toml", {"friction={model = \"spring\", stiffness = 1e5}"});
  EXPECT_EQ(s.contact.tangentialModel, "spring");
  EXPECT_EQ(s.contact.springStiffness, 1e5);
  EXPECT_NE(s.canonical.find("friction.model = \"spring\""), std::string::npos);
  EXPECT_EQ(s.canonical.find("tangential_damping"), std::string::npos);
  EXPECT_THROW(parseScene(text, "s.toml", {"friction=3"}), SceneError);
  try {
    parseScene(text, "s.toml", {"friction={model = \"sprung\"}"});
    FAIL() << "a bad model in a replaced section was accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("--set friction={model = \"sprung\"}:1: [friction] model"), std::string::npos)
        << e.what();
  }
}

TEST(Scene, ShippedScenesParse) {
  for (const auto& entry : fs::directory_iterator(kSceneDir / ".." / ".." / "data" / "scenes")) {
    EXPECT_NO_THROW(loadScene(entry.path().string())) << entry.path();
  }
}
