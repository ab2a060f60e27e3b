// No completed work is lost through the binary: a full disk, a second writer on the same output
// and a damaged checkpoint each give their documented exit code and one message, and leave the
// last good run file readable.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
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

// Where the one chunk of `dataset` lies in the file (address and size in bytes), for the tests
// that damage a file's bytes.
void chunkOf(const std::string& path, const char* dataset, haddr_t* address, hsize_t* size) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  const hid_t set = H5Dopen2(file, dataset, H5P_DEFAULT);
  ASSERT_GE(set, 0);
  hsize_t offset[2];
  unsigned mask = 0;
  const hid_t space = H5Dget_space(set);
  ASSERT_GE(H5Dget_chunk_info(set, space, 0, offset, &mask, address, size), 0) << dataset << " is chunked";
  H5Sclose(space);
  H5Dclose(set);
  H5Fclose(file);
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
  chunkOf(out, "/checkpoint/engine_state", &address, &size);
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

namespace {

// A shell command's exit code, its standard error captured in `err`.
int shell(const std::string& command, std::string* err = nullptr) {
  const fs::path errFile = fs::temp_directory_path() / ("interlock-shell-" + std::to_string(getpid()) + ".err");
  const std::string full = "bash -c 'set -o pipefail; " + command + "' 2> " + errFile.string();
  const int status = std::system(full.c_str());
  if (err) *err = slurp(errFile.string());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

const std::string kPacking = std::string(INTERLOCK_SOURCE_DIR) + "/data/packings/settled-phi0.798-n1000.h5";

}  // namespace

// Standard output is a product (a CSV, JSON): a write to it that fails is an I/O error (4) with
// one message, for every command; a reader that goes away (`| head`) ends the command quietly.
// Before: `analyze ... > /dev/full` and `plan --json > /dev/full` exited 0.
TEST(OutputContract, AFailedWriteToStandardOutputExitsFour) {
  std::string err;
  EXPECT_EQ(shell(kBinary + " plan " + kScene + " --json > /dev/full", &err), 4);
  EXPECT_NE(err.find("interlock plan: cannot write to standard output"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_EQ(shell(kBinary + " analyze " + kPacking + " --per-tap --csv > /dev/full", &err), 4);
  EXPECT_NE(err.find("interlock analyze: cannot write to standard output"), std::string::npos) << err;
  EXPECT_EQ(shell(kBinary + " shape --sphericity 0.798 --json > /dev/full", &err), 4);
  // A reader that stops early: no message (the exit code is the pipe's, 141, or 0).
  shell(kBinary + " analyze " + kPacking + " --per-tap --csv | head -c 10 > /dev/null", &err);
  EXPECT_EQ(err, "");
}

// --force replaces only a regular file that is a run file (or is empty); anything else at the
// path (a text file, a directory, a device, a link) is refused with 2 before any work and left as
// it was. Before: a device and a text file became HDF5 files, a symlink became a regular file,
// and a directory was found only at the final rename (exit 4, after the whole fill).
TEST(OutputContract, ForceReplacesOnlyARunFile) {
  const fs::path dir = scratch("force");
  std::string err;
  const fs::path text = dir / "notes.txt";
  std::ofstream(text) << "not a run\n";
  EXPECT_EQ(shell(kBinary + " run " + kScene + " -o " + text.string() + " --force --no-progress", &err), 2);
  EXPECT_NE(err.find("is not an interlock run file"), std::string::npos) << err;
  EXPECT_EQ(slurp(text.string()), "not a run\n");
  const fs::path folder = dir / "folder.h5";
  fs::create_directories(folder);
  EXPECT_EQ(shell(kBinary + " run " + kScene + " -o " + folder.string() + " --force --no-progress", &err), 2);
  EXPECT_NE(err.find("is a directory"), std::string::npos) << err;
  EXPECT_TRUE(fs::is_directory(folder));
  const fs::path device = dir / "null.h5";
  if (std::system(("mknod " + device.string() + " c 1 3 2> /dev/null").c_str()) == 0) {
    EXPECT_EQ(shell(kBinary + " run " + kScene + " -o " + device.string() + " --force --no-progress", &err), 2);
    EXPECT_NE(err.find("not a regular file"), std::string::npos) << err;
    EXPECT_TRUE(fs::is_character_file(device));
  }
  const fs::path link = dir / "link.h5";
  fs::create_symlink(kPacking, link);
  EXPECT_EQ(shell(kBinary + " run --resume -o " + link.string() + " --taps 6 --no-progress", &err), 2);
  EXPECT_NE(err.find("is a symbolic link"), std::string::npos) << err;
  EXPECT_TRUE(fs::is_symlink(link));
}

// The output may not be one of the run's inputs. Before: `run self.toml -o self.toml --force`
// overwrote the scene, and `--from X.h5 -o X.h5 --force` replaced the source packing.
TEST(OutputContract, AnOutputThatIsAnInputIsRefused) {
  const fs::path dir = scratch("self");
  const fs::path scene = dir / "self.toml";
  fs::copy_file(kScene, scene);
  std::string err;
  EXPECT_EQ(shell(kBinary + " run " + scene.string() + " -o " + scene.string() + " --force --no-progress", &err), 2);
  EXPECT_NE(err.find("is the run's input"), std::string::npos) << err;
  EXPECT_EQ(slurp(scene.string()), slurp(kScene));
  const fs::path packing = dir / "source.h5";
  fs::copy_file(kPacking, packing);
  const std::string paper = std::string(INTERLOCK_SOURCE_DIR) + "/data/scenes/paper.toml";
  EXPECT_EQ(shell(kBinary + " run " + paper + " --from " + packing.string() + " -o " + packing.string() +
                      " --force --no-progress --taps 1", &err), 2);
  EXPECT_NE(err.find("is the run's input"), std::string::npos) << err;
  EXPECT_EQ(slurp(packing.string()), slurp(kPacking));
}

// A lock file that cannot be created is an I/O error naming the directory, not "another run".
// Before: `-o /proc/x.h5` exited 2, "being written by another run (lock ... held)".
TEST(OutputContract, ALockFileThatCannotBeCreatedIsAnIoError) {
  std::string err;
  EXPECT_EQ(shell(kBinary + " run " + kScene + " -o /proc/x.h5 --no-progress", &err), 4);
  EXPECT_NE(err.find("cannot create the lock file /proc/x.h5.lock in the directory /proc"), std::string::npos) << err;
  EXPECT_EQ(err.find("another run"), std::string::npos) << err;
}

// An interrupted run takes its lock file with it, in the taps and in the placement of a large
// fill (which takes seconds). Before: the lock file stayed after every 130/143 exit, and SIGINT
// during the placement killed the run with no message.
TEST(OutputContract, AnInterruptedRunRemovesItsLockFile) {
  const fs::path dir = scratch("interrupt-lock");
  for (const bool placing : {false, true}) {
    const std::string out = (dir / (placing ? "placing.h5" : "tapping.h5")).string();
    const std::string err = out + ".err";
    std::vector<std::string> args = {kScene, "-o", out, "--no-progress"};
    if (placing) args.insert(args.end(), {"--set", "fill.count=1000000", "--set", "container.radius=0.5"});
    const pid_t run = spawn(args, err);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!fs::exists(out + ".lock") && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    ASSERT_TRUE(fs::exists(out + ".lock"));
    std::this_thread::sleep_for(std::chrono::milliseconds(placing ? 300 : 1500));
    kill(run, placing ? SIGINT : SIGTERM);
    EXPECT_EQ(waitFor(run), placing ? 130 : 143) << slurp(err);
    EXPECT_FALSE(fs::exists(out + ".lock")) << slurp(err);
    EXPECT_NE(slurp(err).find("interlock run: interrupted"), std::string::npos) << slurp(err);
    if (placing) {
      EXPECT_NE(slurp(err).find("while the grains were placed"), std::string::npos) << slurp(err);
    }
  }
}

// A large fill is placed in time linear in the grains (a cell grid) and says how far it got every
// two seconds. Before: the placement tested each candidate against every grain placed (58 s for
// 20,000 grains, about a day for the allowed 10^6) and said nothing; this plan of 400,000 grains
// would not have finished within the test's time limit.
TEST(OutputContract, ALargePlacementReportsItsProgress) {
  std::string err;
  const std::string scene = std::string(INTERLOCK_SOURCE_DIR) + "/data/scenes/paper.toml";
  EXPECT_EQ(shell(kBinary + " plan " + scene + " --set fill.count=400000 --set container.radius=0.35 > /dev/null", &err), 0)
      << err;
  EXPECT_NE(err.find("interlock plan: placing the fill: "), std::string::npos) << err;
  EXPECT_NE(err.find(" of 400000 grains ("), std::string::npos) << err;
}

// A run that fails in its fill (an instability) says that no rest state was completed, gives the
// time of the last good state the file holds, and is reported as failed: analyze says so (text
// and JSON), and --resume refuses it as a failed run (2). Before: analyze called it "the fill is
// in progress ... --resume continues it" (no failure in --json), --resume said "no checkpoint",
// the message said completed rest states were in the file, and the time it gave was not the
// file's (the progress line's stream format).
TEST(OutputContract, AFailedFillIsReportedAsFailed) {
  const fs::path dir = scratch("failed-fill");
  const std::string out = (dir / "run.h5").string(), err = (dir / "run.err").string();
  EXPECT_EQ(waitFor(spawn({kScene, "-o", out, "--no-progress", "--set", "contact.normal_stiffness=100"}, err)), 3);
  const std::string message = slurp(err);
  EXPECT_NE(message.find("no rest state was completed"), std::string::npos) << message;
  const io::RunRecord r = io::readRun(out);
  ASSERT_FALSE(r.failure.empty());
  ASSERT_TRUE(r.lastGood.has_value());
  EXPECT_FALSE(r.lastGood->grains.empty()) << "a last good state from the first step on";
  std::ostringstream time;
  time << r.lastGoodTime;
  EXPECT_NE(message.find("(t = " + time.str() + " s, /last_good)"), std::string::npos) << message << " against " << time.str();
  std::string said;
  EXPECT_EQ(shell(kBinary + " analyze " + out, &said), 0) << said;
  EXPECT_EQ(shell(kBinary + " analyze " + out + " > " + (dir / "a.txt").string()), 0);
  EXPECT_NE(slurp((dir / "a.txt").string()).find("the fill failed"), std::string::npos) << slurp((dir / "a.txt").string());
  EXPECT_EQ(shell(kBinary + " analyze " + out + " --json > " + (dir / "a.json").string()), 0);
  const std::string json = slurp((dir / "a.json").string());
  EXPECT_NE(json.find("\"fill_in_progress\": false, \"failure\": \"numerical instability"), std::string::npos) << json;
  EXPECT_EQ(shell(kBinary + " run --resume -o " + out + " --no-progress", &said), 2);
  EXPECT_NE(said.find("stopped on a failure"), std::string::npos) << said;
  EXPECT_EQ(shell(kBinary + " analyze " + out + " --up-to 0", &said), 2);
  EXPECT_NE(said.find("holds no rest state yet"), std::string::npos) << said;  // before: "holds taps 0--1"
}

// A disk too small for the first file: the message says no file was written, not that "the
// previous file is left as it was" (there was none).
TEST(OutputContract, AFirstWriteThatFailsSaysNoFileWasWritten) {
  const fs::path dir = scratch("disk-tiny");
  if (mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=16k") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(errno) << "): needs root";
  const std::string out = (dir / "run.h5").string(), err = (dir.parent_path() / "disk-tiny.err").string();
  const int code = waitFor(spawn({kScene, "-o", out, "--no-progress", "--fill-checkpoint", "0.01"}, err));
  umount(dir.c_str());
  EXPECT_EQ(code, 4) << slurp(err);
  EXPECT_NE(slurp(err).find("no file was written"), std::string::npos) << slurp(err);
  EXPECT_EQ(slurp(err).find("is left as it was"), std::string::npos) << slurp(err);
}

// Every dataset carries a checksum: damage to a rest state's value (bytes of /taps/eta flipped)
// is named by `analyze` (a warning, the value read as NaN, not as another number) and refused by
// --resume (4). Before: only the checkpoint was checksummed, two flipped bytes changed analyze's
// η from 0.4339663249 to 0.4339662332 without a word, and --resume carried the damage on, exit 0.
TEST(OutputContract, DamageToAnyDatasetIsFound) {
  const fs::path dir = scratch("damaged-eta");
  const std::string out = (dir / "run.h5").string();
  ASSERT_EQ(waitFor(spawn({kScene, "-o", out, "--no-progress", "--taps", "2"}, "/dev/null")), 0);
  haddr_t address = 0;
  hsize_t size = 0;
  chunkOf(out, "/taps/eta", &address, &size);
  ASSERT_EQ(size, 3 * sizeof(double) + 4) << "three rest states, uncompressed, and the 4-byte checksum";
  {
    std::fstream f(out, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(address + 9));  // two bytes inside η of rest state 1
    const char junk[2] = {'\x5a', '\x5a'};
    f.write(junk, sizeof junk);
  }
  std::string err;
  EXPECT_EQ(shell(kBinary + " analyze " + out + " > /dev/null", &err), 0);
  EXPECT_NE(err.find("warning: " + out + ": damaged datasets (their checksums fail), read as NaN: /taps/eta"),
            std::string::npos) << err;
  const io::RunRecord r = io::readRun(out);
  ASSERT_EQ(r.damaged.size(), 1U);
  EXPECT_TRUE(std::isnan(r.taps.at("eta")[1]));
  EXPECT_EQ(waitFor(spawn({"--resume", "-o", out, "--taps", "3", "--no-progress"}, (dir / "resume.err").string())), 4);
  EXPECT_NE(slurp((dir / "resume.err").string()).find("/taps/eta"), std::string::npos);
}
