// The command line on bad input: one clear message on stderr and exit code 2, never a crash.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace {

const std::string kBinary = INTERLOCK_BINARY;
const fs::path kSource = INTERLOCK_SOURCE_DIR;

struct Result {
  int code = -1;
  std::string err, out;
};

Result runCli(const std::string& args) {
  // One stderr file per process: CTest runs these tests in parallel.
  const fs::path errFile = fs::temp_directory_path() / ("interlock-cli-stderr-" + std::to_string(getpid()) + ".txt");
  const fs::path outFile = fs::temp_directory_path() / ("interlock-cli-stdout-" + std::to_string(getpid()) + ".txt");
  const std::string command = kBinary + " " + args + " > " + outFile.string() + " 2> " + errFile.string();
  const int status = std::system(command.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::stringstream s;
  s << std::ifstream(errFile).rdbuf();
  r.err = s.str();
  std::stringstream o;
  o << std::ifstream(outFile).rdbuf();
  r.out = o.str();
  return r;
}

}  // namespace

TEST(Cli, EveryMalformedSceneExitsWithCodeTwoAndOneMessage) {
  int files = 0;
  for (const auto& entry : fs::directory_iterator(kSource / "tests/scenes/bad")) {
    std::ifstream in(entry.path());
    std::string first;
    std::getline(in, first);
    const std::string expected = first.substr(10);  // after "# expect: "
    const Result r = runCli("run " + entry.path().string() + " -o " +
                            (fs::temp_directory_path() / ("interlock-cli-" + std::to_string(getpid()) + ".h5")).string() +
                            " --no-progress");
    EXPECT_EQ(r.code, 2) << entry.path() << "\n" << r.err;
    EXPECT_NE(r.err.find(expected), std::string::npos) << entry.path() << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
    ++files;
  }
  EXPECT_GE(files, 15);
}

TEST(Cli, ImpossibleRequestsAreRefused) {
  const std::string scene = (kSource / "data/scenes/collision-head-on.toml").string();
  const std::string out =
      " -o " + (fs::temp_directory_path() / ("interlock-cli-" + std::to_string(getpid()) + ".h5")).string() + " --no-progress";
  // A sphericity no grain reaches.
  Result r = runCli("run " + scene + " --set grain.sphericity=0.3" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("outside the reachable range"), std::string::npos) << r.err;
  // A time step beyond the stability limit.
  r = runCli("run " + scene + " --set run.dt=1e-4" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("beyond the stability limit"), std::string::npos) << r.err;
  // A key that does not exist, from --set.
  r = runCli("run " + scene + " --set contact.normal_stifness=1e5" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("did you mean 'normal_stiffness'"), std::string::npos) << r.err;
  // Command-line parse errors (a non-number, a non-integer, a misspelt option) exit with 2 too.
  for (const char* bad : {" --taps abc", " --taps 1.5", " --engin dem", " --seed -1", " --seed 1e23", " --seed 1.5",
                          " --seed 9223372036854775808"}) {
    r = runCli("run " + scene + bad + out);
    EXPECT_EQ(r.code, 2) << bad << ": " << r.err;
  }
  EXPECT_EQ(runCli("--help").code, 0);
  // A missing scene file and an unknown engine.
  EXPECT_EQ(runCli("run /nonexistent.toml" + out).code, 2);
  EXPECT_EQ(runCli("run " + scene + " --engine physx" + out).code, 2);
  // An output in a directory that does not exist: an I/O error at once, before any work.
  r = runCli("run " + scene + " -o /nonexistent/x.h5 --resume --no-progress");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("/nonexistent"), std::string::npos) << r.err;
  // bench --set is checked like run --set: a typo, and a step fraction below the spring's limit.
  const std::string packing = (kSource / "data/packings/settled-phi0.798-n1000.h5").string();
  r = runCli("bench " + packing + " --engines dem --threads 1 --steps 1 --set integration.verlet_skn=1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("did you mean 'verlet_skin'"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
  r = runCli("bench " + packing + " --engines dem --threads 1 --steps 1 --set integration.dt_fraction=1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("dt_fraction"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
  // bench --adaptive adds one configuration: the choice over the most threads given, after the fixed ones.
  r = runCli("bench " + packing + " --engines dem --threads 1 2 --steps 1 --json --adaptive");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 4) << r.out;  // three configurations and the memory line
  EXPECT_NE(r.out.find("\"threads\": 2, \"engine_threads\": 2, \"steps\": 1, \"adaptive\": true"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("\"threads\": 2, \"engine_threads\": 2, \"steps\": 1, \"adaptive\": false"), std::string::npos)
      << r.out;
  // Its JSON says which threads an engine really steps on (what docs/performance.md's tables print):
  // Bullet asked for two steps on two.
  r = runCli("bench " + packing + " --engines bullet --threads 2 --steps 1 --json");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"engine\": \"bullet\", \"threads\": 2, \"engine_threads\": 2"), std::string::npos) << r.out;
  // Errors that used to abort (134): an unknown engine and a too narrow container in bench, an
  // output directory that cannot be made in compare. Each is one message and its code.
  r = runCli("bench " + packing + " --engines foo --threads 1 --steps 1");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("unknown engine 'foo'"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one message: " << r.err;
  r = runCli("bench " + packing + " --engines dem --threads 1 --steps 1 --set container.radius=0.001");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("too narrow"), std::string::npos) << r.err;
  r = runCli("compare " + (kSource / "data/scenes/quick.toml").string() + " --output-dir /proc/nope");
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_NE(r.err.find("/proc/nope"), std::string::npos) << r.err;
  // A scene may be left out only by a resume with an output.
  r = runCli("run -o x.h5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("a scene file is required"), std::string::npos) << r.err;
  r = runCli("run --resume -o /tmp/interlock-cli-no-such-run.h5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("nothing to start"), std::string::npos) << r.err;
}

// An existing output is never replaced silently: refused (2) unless --resume or --force; a
// --resume on a missing file starts the run and says so.
TEST(Cli, AnExistingOutputIsRefusedWithoutResumeOrForce) {
  const std::string scene = (kSource / "data/scenes/collision-head-on.toml").string();
  const fs::path dir = fs::temp_directory_path() / ("interlock-cli-out-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string output = (dir / "x.h5").string();
  { std::ofstream(output) << "not a run file, but someone's"; }
  Result r = runCli("run " + scene + " -o " + output + " --no-progress");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("exists: --resume continues it, --force replaces it"), std::string::npos) << r.err;
  std::ifstream in(output);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()),
            "not a run file, but someone's") << "the refused file must be untouched";
  // --force replaces a run file, not someone's file (docs/output.md).
  r = runCli("run " + scene + " -o " + output + " --no-progress --force");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("is not an interlock run file"), std::string::npos) << r.err;
  fs::remove(output);
  EXPECT_EQ(runCli("run " + scene + " -o " + output + " --no-progress").code, 0);
  EXPECT_EQ(runCli("run " + scene + " -o " + output + " --no-progress --force").code, 0);
  fs::remove(output);
  r = runCli("run " + scene + " -o " + output + " --no-progress --resume");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("does not exist: starting the run"), std::string::npos) << r.out;
  fs::remove_all(dir);
}

TEST(Cli, ShapeRejectsBadSphericities) {
  for (const char* bad : {"1.2", "0.3", "abc"}) {
    const Result r = runCli(std::string("shape --sphericity ") + bad);
    EXPECT_NE(r.code, 0) << bad;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << bad << ": " << r.err;
  }
  EXPECT_EQ(runCli("shape --sphericity 0.494 --json").code, 0);
}

// A grain from a spheres file: its properties for the shipped clumps; a bad file is one line
// naming the file, the line and what is wrong, exit 2 (tried by breaking each).
TEST(Cli, ShapeOfASpheresFileAndItsBadInput) {
  const Result dimer = runCli("shape --spheres " + (kSource / "data/grains/dimer.csv").string() + " --json");
  EXPECT_EQ(dimer.code, 0) << dimer.err;
  EXPECT_NE(dimer.out.find("\"feret_ratio\": 1.6,"), std::string::npos) << dimer.out;  // 1.6 D long, 1 D wide
  EXPECT_NE(dimer.out.find("\"arm_ratio\": null"), std::string::npos) << dimer.out;
  EXPECT_EQ(runCli("shape --spheres " + (kSource / "data/grains/tetrahedron.csv").string()).code, 0);
  const fs::path dir = fs::temp_directory_path() / "interlock-cli-spheres";
  fs::create_directories(dir);
  const std::pair<const char*, const char*> bad[] = {
      {"# units: m\n0, 0, 0\n", "bad.csv:2: expected 4 values (x, y, z, radius), got 3"},
      {"# units: mm\n0, 0, 0, 1\n", "bad.csv:1: unknown unit 'mm'"},
      {"0, 0, 0, 1\n", "bad.csv:1: the first line must state the units"},
      {"# units: m\n0, 0, zero, 1\n", "bad.csv:2: column 3: 'zero' is not a finite number"},
      {"# units: m\n0, 0, 0, 1\n0, 0, 9, 1\n", "sphere 2 touches none of the spheres joined to sphere 1"},
  };
  for (const auto& [text, expected] : bad) {
    std::ofstream(dir / "bad.csv") << text;
    const Result r = runCli("shape --spheres " + (dir / "bad.csv").string());
    EXPECT_EQ(r.code, 2) << text;
    EXPECT_NE(r.err.find(expected), std::string::npos) << text << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_EQ(runCli("shape --spheres nonesuch.csv").code, 2);
}

// export: a subcommand is required, and a deck needs a directory; a scene LAMMPS cannot run is
// refused with exit 2.
TEST(Cli, ExportSaysWhatItNeeds) {
  const Result none = runCli("export");
  EXPECT_EQ(none.code, 2);
  EXPECT_NE(none.err.find("lammps"), std::string::npos) << none.err;
  const Result noDir = runCli("export lammps " + (kSource / "data/scenes/quick.toml").string());
  EXPECT_EQ(noDir.code, 2);
  EXPECT_NE(noDir.err.find("--output"), std::string::npos) << noDir.err;
  const fs::path dir = fs::temp_directory_path() / ("interlock-cli-export-" + std::to_string(getpid()));
  const Result ok = runCli("export lammps " + (kSource / "data/scenes/quick.toml").string() + " -o " + dir.string());
  EXPECT_EQ(ok.code, 0) << ok.err;
  EXPECT_TRUE(fs::exists(dir / "in.interlock"));
  const Result clamped = runCli("export lammps " + (kSource / "data/scenes/quick.toml").string() +
                                " --set contact.clamp_attractive=true -o " + dir.string());
  EXPECT_EQ(clamped.code, 2);
  EXPECT_NE(clamped.err.find("clamp_attractive"), std::string::npos) << clamped.err;
}

// compare --reuse stands a complete run file in for a run only when it was made from the same
// scene text, overrides, engine and seed; anything else is run again (and said so).
TEST(Cli, CompareReusesOnlyMatchingRunFiles) {
  const std::string scene = (kSource / "data/scenes/collision-head-on.toml").string();
  const fs::path dir = fs::temp_directory_path() / ("interlock-cli-reuse-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const fs::path log = dir.string() + ".txt";
  auto compare = [&](const std::string& extra) {
    const std::string command = kBinary + " compare " + scene + " --reuse --output-dir " + dir.string() + extra + " > " +
                                log.string() + " 2>&1";
    const int status = std::system(command.c_str());
    std::stringstream s;
    s << std::ifstream(log).rdbuf();
    return std::make_pair(WIFEXITED(status) ? WEXITSTATUS(status) : -1, s.str());
  };
  auto [code, text] = compare("");
  EXPECT_EQ(code, 0) << text;
  EXPECT_EQ(text.find("reused"), std::string::npos) << text;
  std::tie(code, text) = compare("");
  EXPECT_EQ(code, 0) << text;
  EXPECT_NE(text.find("reused dem seed 1"), std::string::npos) << text;
  EXPECT_NE(text.find("reused bullet seed 1"), std::string::npos) << text;
  std::tie(code, text) = compare(" --set integration.dt_fraction=40");
  EXPECT_EQ(code, 0) << text;
  EXPECT_NE(text.find("different overrides"), std::string::npos) << text;
  EXPECT_EQ(text.find("reused"), std::string::npos) << text;
  fs::remove_all(dir);
  fs::remove(log);
}

// compare --json: stdout holds one JSON object (progress goes to stderr) whose verdict is the
// exit code's; a threshold below zero puts every row beyond it, so the verdict must turn.
TEST(Cli, CompareJsonHoldsTheRowsAndTheVerdict) {
  const std::string scene = (kSource / "data/scenes/fill500.toml").string();
  const fs::path dir = fs::temp_directory_path() / ("interlock-cli-json-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string compare = "compare " + scene + " --set fill.count=20 --seeds 2 --reuse --json --output-dir " + dir.string();
  Result r = runCli(compare);
  EXPECT_EQ(r.code, 0) << r.err;
  const std::string& text = r.out;
  ASSERT_FALSE(text.empty());
  EXPECT_EQ(text.front(), '{') << text;
  EXPECT_EQ(text.find('\n'), text.size() - 1) << "one line: " << text;
  EXPECT_NE(r.err.find("ran dem seed 1"), std::string::npos) << "progress on stderr: " << r.err;
  EXPECT_NE(text.find("{\"observable\": \"eta\", \"tap\": \"0\", \"dem\": {\"mean\": "), std::string::npos) << text;
  EXPECT_NE(text.find("\"n\": 2}"), std::string::npos) << text;
  EXPECT_NE(text.find("\"verdict\": \"AGREE\""), std::string::npos) << text;
  r = runCli(compare + " --threshold -1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("\"beyond\": true"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"verdict\": \"DISAGREE\""), std::string::npos) << r.out;
  fs::remove_all(dir);
}

// A scene that asks for two threads says what each engine steps on: the DEM both, Bullet one,
// said in words (not a silent "2 thread(s)" for an engine that uses one) and in the JSON.
TEST(Cli, PlanSaysWhichThreadsTheEngineUses) {
  const std::string scene = (kSource / "data/scenes/quick.toml").string() + " --set integration.threads=2";
  Result r = runCli("plan " + scene + " --engine dem");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("seed 1, 2 threads)"), std::string::npos) << r.out;
  r = runCli("plan " + scene + " --engine bullet");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("seed 1, 2 threads)"), std::string::npos) << r.out;
  r = runCli("plan " + scene + " --engine bullet --json");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("\"threads\": 2, \"engine_threads\": 2,"), std::string::npos) << r.out;
}

// plan's --seed is the run's (digits only, 0 .. 2^63-1) and --placement needs --json; measure
// names a file it cannot read (4) and refuses a file whose scene has no container (2).
TEST(Cli, PlanAndMeasureRefuseBadInput) {
  const std::string scene = (kSource / "data/scenes/quick.toml").string();
  Result r = runCli("plan " + scene + " --seed -1 --json");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("the seed must be a whole number"), std::string::npos) << r.err;
  r = runCli("plan " + scene + " --placement");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--json"), std::string::npos) << r.err;
  r = runCli("measure /nonexistent/run.h5");
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_NE(r.err.find("interlock measure: "), std::string::npos) << r.err;
  const fs::path out = fs::temp_directory_path() / ("interlock-cli-measure-" + std::to_string(getpid()) + ".h5");
  r = runCli("run " + (kSource / "data/scenes/collision-head-on.toml").string() + " -o " + out.string() + " --force");
  ASSERT_EQ(r.code, 0) << r.err;
  r = runCli("measure " + out.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("no [container]"), std::string::npos) << r.err;
  fs::remove(out);
  fs::path xdmf = out;
  fs::remove(xdmf.replace_extension(".xdmf"));
}

// JSON output escapes what a path may hold: a scene named a"b\c.toml stays one valid string.
TEST(Cli, PlanJsonEscapesTheScenePath) {
  const fs::path dir = fs::temp_directory_path() / ("interlock-cli-escape-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const fs::path scene = dir / "a\"b\\c.toml";
  fs::copy_file(kSource / "data/scenes/quick.toml", scene, fs::copy_options::overwrite_existing);
  const Result r = runCli("plan '" + scene.string() + "' --json");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("a\\\"b\\\\c.toml\", \"engine\""), std::string::npos) << r.out;
  fs::remove_all(dir);
}

// Messages that say what happened (issue 41's "unclear messages"), each compared with what the
// command said before: an unknown command ("A subcommand is required"), `help run` ("argument
// was not expected: help"), --fill-checkpoint 0 (a 309-digit bound) and nan (accepted), an
// unquoted string in --set (no hint), --taps -1 (reported as --set tapping.taps=-1), analyze of
// a missing file, a directory, an empty file and a text file (all "H5Fopen failed"), -o ""
// (./SCENE.h5 written silently).
TEST(Cli, MessagesSayWhatHappened) {
  const std::string scene = (kSource / "tests/scenes/kill-resume.toml").string();
  const fs::path dir = fs::temp_directory_path() / ("interlock-cli-messages-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string out = " -o " + (dir / "x.h5").string() + " --no-progress";
  Result r = runCli("frob");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown command 'frob' (commands: "), std::string::npos) << r.err;
  r = runCli("help run");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("--resume"), std::string::npos) << r.out;
  for (const char* bad : {"0", "nan", "-5"}) {
    r = runCli("run " + scene + out + " --fill-checkpoint " + bad);
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_NE(r.err.find("--fill-checkpoint expects a positive number of seconds, got '" + std::string(bad) + "'"),
              std::string::npos) << r.err;
    EXPECT_LT(r.err.size(), 200u) << r.err;
  }
  r = runCli("run " + scene + out + " --set run.engine=bullet");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("a string needs quotes: --set 'run.engine=\"bullet\"'"), std::string::npos) << r.err;
  r = runCli("run " + scene + out + " --taps -1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--taps expects a whole number of taps, 0 or more, got '-1'"), std::string::npos) << r.err;
  // A value out of what the grain allows is reported against the --set that gave it (before:
  // against the scene file, which does not hold it).
  r = runCli("plan " + scene + " --set container.radius=0.001");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("interlock plan: --set container.radius=0.001: [container] radius"), std::string::npos) << r.err;
  r = runCli("run " + scene + " -o '' --no-progress");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("the output path is empty"), std::string::npos) << r.err;
  const fs::path empty = dir / "empty.h5", text = dir / "text.h5";
  { std::ofstream e(empty); }
  { std::ofstream t(text); t << "hello\n"; }
  const std::vector<std::pair<std::string, std::string>> files = {{(dir / "missing.h5").string(), "no such file"},
                                                                  {dir.string(), "is a directory"},
                                                                  {empty.string(), "is empty"},
                                                                  {text.string(), "is not an HDF5 file"}};
  for (const auto& [file, said] : files) {
    r = runCli("analyze " + file);
    EXPECT_EQ(r.code, 4) << file;
    EXPECT_NE(r.err.find(said), std::string::npos) << r.err;
  }
  fs::remove_all(dir);
}
