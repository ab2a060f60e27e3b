// Kill -9 at random moments and resume: the result equals the uninterrupted run bit for bit,
// and the output file is readable after every kill.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>
#include <iterator>
#include <filesystem>
#include <random>
#include <thread>

#include "io/run_file.hpp"
#include "run_process.hpp"

using namespace interlock;
namespace fs = std::filesystem;

namespace {

const std::string kBinary = INTERLOCK_BINARY;
const std::string kScene = std::string(INTERLOCK_SOURCE_DIR) + "/tests/scenes/kill-resume.toml";

// `interlock run ARGS` (tests/run_process.hpp).
pid_t spawn(std::vector<std::string> args, const std::string& errPath = "/dev/null") {
  return interlock::testing::spawnRun(kBinary, std::move(args), errPath);
}

pid_t start(const std::string& engine, const std::string& output, bool resume) {
  // The fill is checkpointed every 20 ms of wall time, so that kills during the fill resume too.
  std::vector<std::string> args = {kScene, "--engine", engine, "-o", output, "--no-progress", "--fill-checkpoint", "0.02"};
  if (resume) args.push_back("--resume");
  return spawn(args);
}

using interlock::testing::waitFor;

void expectSameBits(const std::vector<double>& a, const std::vector<double>& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0) << what << " differs";
}

// The per-rest-state profiles (eta_profile): every row back through each resume's read.
void expectSameProfiles(const io::RunRecord& a, const io::RunRecord& b) {
  ASSERT_EQ(a.profiles.count("eta_profile"), 1u);  // the scene observes it (the default: all)
  ASSERT_EQ(a.profiles.size(), b.profiles.size());
  for (const auto& [name, rows] : a.profiles) {
    ASSERT_EQ(rows.size(), a.tapCount()) << name;
    ASSERT_EQ(b.profiles.at(name).size(), rows.size()) << name;
    for (std::size_t t = 0; t < rows.size(); ++t)
      expectSameBits(rows[t], b.profiles.at(name)[t], "/profiles/" + name + " row " + std::to_string(t));
  }
}

std::vector<double> flatten(const std::vector<engine::GrainState>& grains) {
  std::vector<double> out;
  for (const auto& s : grains)
    for (double v : {s.position.x(), s.position.y(), s.position.z(), s.orientation.w(), s.orientation.x(), s.orientation.y(),
                     s.orientation.z(), s.velocity.x(), s.velocity.y(), s.velocity.z(), s.angularVelocity.x(),
                     s.angularVelocity.y(), s.angularVelocity.z()})
      out.push_back(v);
  return out;
}

class Resume : public ::testing::TestWithParam<std::string> {};

}  // namespace

TEST_P(Resume, KilledDuringTheFillAndTheTapsAndResumedEqualsTheUninterruptedRun) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests";
  fs::create_directories(dir);
  const std::string reference = (dir / ("resume-ref-" + GetParam() + ".h5")).string();
  const std::string killed = (dir / ("resume-killed-" + GetParam() + ".h5")).string();
  fs::remove(killed);
  fs::remove(reference);

  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(waitFor(start(GetParam(), reference, false)), 0);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Kill at random moments; a fixed seed keeps the test repeatable. A kill counts only if the
  // run it stops had itself resumed from a checkpoint: one of the fill (no rest state yet, the
  // engine mid-relaxation) or one after a tap. So a restore that got anything wrong (forces,
  // contact history, the step count, the relaxation's progress) changes the bits below.
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> moment(0.02 * seconds, 0.12 * seconds);
  std::uniform_real_distribution<double> fillMoment(0.0, 0.02 * seconds);
  struct Saved {
    bool exists = false, inFill = false;
    long tapsDone = -1;
  };
  auto saved = [&]() -> Saved {
    if (!fs::exists(killed)) return {};
    const io::RunRecord r = io::readRun(killed);
    if (!r.checkpoint) return {};
    return {true, r.checkpoint->inFill, r.checkpoint->inFill ? -1 : r.checkpoint->tapsDone};
  };
  int fillKills = 0, tapKills = 0;
  for (int attempt = 0; attempt < 80 && (fillKills < 2 || tapKills < 5); ++attempt) {
    const Saved before = saved();
    const pid_t pid = start(GetParam(), killed, before.exists);
    const bool fillWanted = fillKills < 2;
    if (!before.exists || (before.inFill && !fillWanted) || (!before.inFill && before.tapsDone < 1)) {
      // Wait (at most the reference run's duration) for the next kind of checkpoint wanted.
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
      while (std::chrono::steady_clock::now() < deadline && waitpid(pid, nullptr, WNOHANG) == 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        const Saved now = saved();
        if (now.exists && (fillWanted ? true : now.tapsDone >= 1)) break;
      }
    } else {
      std::this_thread::sleep_for(std::chrono::duration<double>(before.inFill ? fillMoment(rng) : moment(rng)));
    }
    if (kill(pid, SIGKILL) != 0 || waitFor(pid) == 0) break;  // it had already finished
    if (before.exists && before.inFill) ++fillKills;
    if (before.exists && !before.inFill && before.tapsDone >= 1) ++tapKills;
    EXPECT_NO_THROW(io::readRun(killed)) << "the file must stay readable after a kill";
  }
  EXPECT_GE(fillKills, 2) << "killed runs that had resumed from a checkpoint of the fill";
  EXPECT_GE(tapKills, 5) << "killed runs that had resumed from a checkpoint with taps";
  auto tapsDone = [&] { return saved().tapsDone; };
  // Finish the run: a resume too.
  ASSERT_GE(tapsDone(), 1);
  ASSERT_EQ(waitFor(start(GetParam(), killed, true)), 0);

  const io::RunRecord a = io::readRun(reference), b = io::readRun(killed);
  ASSERT_TRUE(b.complete);
  ASSERT_EQ(a.tapNames, b.tapNames);
  for (const std::string& name : a.tapNames) {
    if (name == "wall_seconds") continue;  // wall-clock time is the one thing that may differ
    expectSameBits(a.taps.at(name), b.taps.at(name), "/taps/" + name);
  }
  expectSameProfiles(a, b);
  ASSERT_EQ(a.snapshots.size(), b.snapshots.size());
  for (std::size_t s = 0; s < a.snapshots.size(); ++s) {
    EXPECT_EQ(a.snapshots[s].tap, b.snapshots[s].tap);
    expectSameBits(flatten(a.snapshots[s].grains), flatten(b.snapshots[s].grains), "snapshot " + std::to_string(s));
    expectSameBits(a.snapshots[s].normalForcesOverWeight, b.snapshots[s].normalForcesOverWeight,
                   "forces of snapshot " + std::to_string(s));
  }
  expectSameBits(a.checkpoint->engineState, b.checkpoint->engineState, "final engine state");
}

namespace {
int runWith(const std::vector<std::string>& args) { return waitFor(spawn(args)); }
int runWith(const std::vector<std::string>& args, const std::string& errPath) {
  return waitFor(interlock::testing::spawnRun(kBinary, args, errPath));
}
std::string slurpFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
}  // namespace

// SIGTERM (and SIGINT) during a tap: the run says where it stopped and how to go on, exits with
// 128 + 15, and the file holds the completed rest states, from which --resume finishes it.
TEST(Interrupt, SigtermSaysWhereItStoppedAndTheFileResumes) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests";
  fs::create_directories(dir);
  const std::string output = (dir / "interrupt.h5").string(), log = (dir / "interrupt.log").string();
  fs::remove(output);
  const pid_t pid = spawn({kScene, "-o", output, "--no-progress"}, log);
  // Wait for the first tap in the file (at most a minute), then interrupt the run.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  long done = -1;
  while (std::chrono::steady_clock::now() < deadline && done < 1) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (fs::exists(output)) done = io::readRun(output).checkpoint->tapsDone;
  }
  ASSERT_GE(done, 1) << "the run never wrote a tap";
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGTERM);
  std::ifstream in(log);
  const std::string err((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(err.find("interrupted at tap "), std::string::npos) << err;
  EXPECT_NE(err.find("resume with --resume"), std::string::npos) << err;
  const io::RunRecord r = io::readRun(output);
  EXPECT_FALSE(r.complete);
  // A resume may extend a run, never shorten it: --taps between the taps done and the 8 the
  // run was made for is refused (it used to mark the run complete early).
  EXPECT_EQ(runWith({kScene, "-o", output, "--no-progress", "--resume", "--taps", std::to_string(r.checkpoint->tapsDone)}), 2);
  // The same command with --resume finishes it (another engine or overrides would be refused).
  EXPECT_EQ(runWith({kScene, "-o", output, "--no-progress", "--resume"}), 0);
  EXPECT_TRUE(io::readRun(output).complete);
}


// --resume is strict and extendable: other overrides, another seed or another scene are refused
// (exit 2, the file untouched); --taps N beyond the recorded count extends a finished run, and
// the extended run equals an uninterrupted N-tap run bit for bit.
TEST(ResumeContract, ExtendsAFinishedRunAndRefusesAnotherRun) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests";
  fs::create_directories(dir);
  const std::string extended = (dir / "extended.h5").string(), straight = (dir / "straight.h5").string();
  const std::string common = "--no-progress";
  ASSERT_EQ(runWith({kScene, "--taps", "3", "-o", extended, "--force", common}), 0);
  ASSERT_EQ(runWith({kScene, "--taps", "6", "-o", straight, "--force", common}), 0);
  const std::vector<double> before = io::readRun(extended).checkpoint->engineState;
  EXPECT_EQ(runWith({kScene, "--taps", "3", "-o", extended, "--resume", "--set", "contact.restitution=0.5", common}), 2);
  EXPECT_EQ(runWith({kScene, "--taps", "3", "-o", extended, "--resume", "--seed", "7", common}), 2);
  EXPECT_EQ(runWith({std::string(INTERLOCK_SOURCE_DIR) + "/tests/scenes/short-tapping.toml", "--taps", "3", "-o", extended,
                     "--resume", common}),
            2);
  EXPECT_EQ(runWith({kScene, "--taps", "2", "-o", extended, "--resume", common}), 2) << "fewer taps than recorded";
  expectSameBits(io::readRun(extended).checkpoint->engineState, before, "a refused resume must leave the file as it was");
  ASSERT_EQ(runWith({kScene, "--taps", "6", "-o", extended, "--resume", common}), 0);
  const io::RunRecord a = io::readRun(straight), b = io::readRun(extended);
  ASSERT_TRUE(b.complete);
  for (const std::string& name : a.tapNames) {
    if (name == "wall_seconds") continue;
    expectSameBits(a.taps.at(name), b.taps.at(name), "/taps/" + name);
  }
  expectSameProfiles(a, b);
  ASSERT_EQ(a.snapshots.size(), b.snapshots.size());
  for (std::size_t s = 0; s < a.snapshots.size(); ++s) {
    EXPECT_EQ(a.snapshots[s].tap, b.snapshots[s].tap);
    expectSameBits(flatten(a.snapshots[s].grains), flatten(b.snapshots[s].grains), "snapshot " + std::to_string(s));
  }
  expectSameBits(a.checkpoint->engineState, b.checkpoint->engineState, "final engine state");
  EXPECT_EQ(b.overrides, a.overrides) << "the extended file records what was run";
  EXPECT_EQ(b.resumes.rfind("tap 3: ", 0), 0u) << "which build continued after tap 3: " << b.resumes;
  EXPECT_TRUE(a.resumes.empty());
}

// --resume compares what the run means, not how it was asked for: an override that repeats a
// recorded value (`--engine dem` on a DEM run, `--seed 1` on a seed-1 run) or a scene file that
// differs only by a comment asks for the same run, and a real difference is named. Before: the
// first two exited 2 ("overrides differ"), the third was refused without saying what differs.
TEST(ResumeContract, TheSameRunAskedForAnotherWayResumes) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests" / "resume-meaning";
  fs::create_directories(dir);
  const std::string out = (dir / "run.h5").string();
  ASSERT_EQ(runWith({kScene, "--engine", "dem", "--taps", "2", "-o", out, "--force", "--no-progress"}), 0);
  const fs::path commented = dir / "commented.toml";
  {
    std::ifstream in(kScene);
    std::ofstream copy(commented);
    copy << "# the same scene, with a comment\n" << in.rdbuf();
  }
  const std::string err = (dir / "resume.err").string();
  EXPECT_EQ(runWith({kScene, "--engine", "dem", "--taps", "3", "-o", out, "--resume", "--no-progress"}, err), 0)
      << slurpFile(err);
  EXPECT_EQ(runWith({kScene, "--engine", "dem", "--seed", "1", "--taps", "4", "-o", out, "--resume", "--no-progress"}, err), 0)
      << slurpFile(err);
  EXPECT_EQ(runWith({commented.string(), "--engine", "dem", "--taps", "4", "-o", out, "--resume", "--no-progress"}, err), 0)
      << slurpFile(err);
  EXPECT_EQ(runWith({kScene, "--engine", "dem", "--set", "contact.restitution=0.5", "-o", out, "--resume", "--no-progress"}, err),
            2);
  EXPECT_NE(slurpFile(err).find("contact.restitution: 0.25 in the file, 0.5 here"), std::string::npos) << slurpFile(err);
  EXPECT_EQ(runWith({"--engine", "bullet", "-o", out, "--resume", "--no-progress"}, err), 2);
  EXPECT_NE(slurpFile(err).find("run.engine: \"dem\" in the file, \"bullet\" here"), std::string::npos) << slurpFile(err);
}

INSTANTIATE_TEST_SUITE_P(AllEngines, Resume, ::testing::Values("dem", "bullet"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
