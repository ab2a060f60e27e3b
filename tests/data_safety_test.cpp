// No completed work is lost through the binary: a full disk, a second writer on the same output
// and a damaged checkpoint each give their documented exit code and one message, and leave the
// last good run file readable.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "io/run_file.hpp"
#include "run_process.hpp"

using namespace interlock;
namespace fs = std::filesystem;

namespace {

const std::string kBinary = INTERLOCK_BINARY;
const std::string kScene = std::string(INTERLOCK_SOURCE_DIR) + "/tests/scenes/kill-resume.toml";

pid_t spawn(std::vector<std::string> args, const std::string& errPath) {
  return interlock::testing::spawnRun(kBinary, std::move(args), errPath);
}

using interlock::testing::waitFor;

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace

// A disk that fills up during a run: the write that does not fit stops the run with exit 4 and
// a message naming the file, and the run file on disk is the previous complete one (readable,
// its rest states intact, no temporary file left). The disk is a 6 MB tmpfs and the run records
// a trajectory (about 1.3 MB per tap), so it fills after a few rest states.
TEST(DataSafety, AFullDiskStopsTheRunWithExitFourAndKeepsTheLastGoodFile) {
  const fs::path dir = scratch("disk-full");
  if (mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=6m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(errno) << "): needs root";
  const std::string out = (dir / "run.h5").string(), err = (dir.parent_path() / "disk-full.err").string();
  const int code = waitFor(spawn({kScene, "-o", out, "--no-progress", "--set", "output.trajectory_every=100"}, err));
  const std::string message = slurp(err);
  EXPECT_EQ(code, 4) << message;
  EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
  EXPECT_NE(message.find("is left as it was"), std::string::npos) << message;
  EXPECT_EQ(message.find("HDF5-DIAG"), std::string::npos) << "no library diagnostics: " << message;
  io::RunRecord r;
  EXPECT_NO_THROW(r = io::readRun(out));
  EXPECT_GE(r.tapCount(), 1U);
  EXPECT_FALSE(r.complete);
  EXPECT_TRUE(r.checkpoint.has_value());
  EXPECT_FALSE(fs::exists(out + ".tmp"));
  umount(dir.c_str());
}

// Two runs on one output: while the first holds it, a second (even with --force) is refused
// with exit 2 and a message, and the first finishes unharmed.
TEST(DataSafety, ASecondWriterOnTheSameOutputIsRefused) {
  const fs::path dir = scratch("second-writer");
  const std::string out = (dir / "run.h5").string();
  const pid_t first = spawn({kScene, "-o", out, "--no-progress"}, (dir / "first.err").string());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!fs::exists(out + ".lock") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_TRUE(fs::exists(out + ".lock"));
  const std::string err = (dir / "second.err").string();
  const int second = waitFor(spawn({kScene, "-o", out, "--no-progress", "--force", "--seed", "7"}, err));
  EXPECT_EQ(second, 2);
  EXPECT_NE(slurp(err).find("is being written by another run"), std::string::npos) << slurp(err);
  ASSERT_EQ(waitFor(first), 0) << slurp((dir / "first.err").string());
  const io::RunRecord r = io::readRun(out);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.seed, 1U) << "the file is the first run's";
  EXPECT_FALSE(fs::exists(out + ".lock")) << "a run that ends normally removes its lock file";
}

// A damaged checkpoint is reported as damaged (its fletcher32 checksum fails), not as a
// numerical instability: --resume exits 4 naming the checkpoint, and the rest states still read.
TEST(DataSafety, ADamagedCheckpointIsReportedAsDamaged) {
  const fs::path dir = scratch("damaged");
  const std::string out = (dir / "run.h5").string();
  ASSERT_EQ(waitFor(spawn({kScene, "-o", out, "--no-progress", "--taps", "2"}, "/dev/null")), 0);
  // Find the bytes of the checkpoint's engine state (one chunk) and flip some in the middle.
  haddr_t address = 0;
  hsize_t size = 0;
  {
    const hid_t file = H5Fopen(out.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const hid_t set = H5Dopen2(file, "/checkpoint/engine_state", H5P_DEFAULT);
    ASSERT_GE(set, 0);
    hsize_t offset[1];
    unsigned mask = 0;
    const hid_t space = H5Dget_space(set);
    ASSERT_GE(H5Dget_chunk_info(set, space, 0, offset, &mask, &address, &size), 0);
    H5Sclose(space);
    H5Dclose(set);
    H5Fclose(file);
  }
  ASSERT_GT(size, 64U);
  {
    std::fstream f(out, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(address + size / 2));
    const char junk[8] = {'d', 'a', 'm', 'a', 'g', 'e', 'd', '!'};
    f.write(junk, sizeof junk);
  }
  const std::string err = (dir / "resume.err").string();
  const int code = waitFor(spawn({"--resume", "-o", out, "--taps", "3", "--no-progress"}, err));
  EXPECT_EQ(code, 4);
  EXPECT_NE(slurp(err).find("checkpoint"), std::string::npos) << slurp(err);
  EXPECT_NE(slurp(err).find("damaged"), std::string::npos) << slurp(err);
  EXPECT_EQ(slurp(err).find("instability"), std::string::npos) << slurp(err);
  io::RunRecord r;
  ASSERT_NO_THROW(r = io::readRun(out));
  EXPECT_EQ(r.tapCount(), 3U) << "the rest states still read";
  EXPECT_FALSE(r.checkpointDamage.empty());
}

// In a log (stderr not a terminal) the progress is one line per rest state, without carriage
// returns; a seed above 2^53 is stored exactly (an unsigned 64-bit integer, not a float64).
TEST(DataSafety, LogsHaveOneLinePerTapAndSeedsSurviveExactly) {
  const fs::path dir = scratch("log-and-seed");
  const std::string out = (dir / "run.h5").string(), err = (dir / "run.err").string();
  ASSERT_EQ(waitFor(spawn({kScene, "-o", out, "--taps", "2", "--seed", "9007199254740993"}, err)), 0) << slurp(err);
  const std::string log = slurp(err);
  EXPECT_EQ(log.find('\r'), std::string::npos) << "no carriage return in a log";
  for (const char* line : {"  tap 0/2 ", "  tap 1/2 ", "  tap 2/2 "}) EXPECT_NE(log.find(line), std::string::npos) << line << log;
  EXPECT_EQ(io::readRun(out).seed, 9007199254740993ULL);
}
