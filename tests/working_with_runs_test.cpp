// Working with runs: the per-tap table, units on every dataset, a run started from another
// run's rest state (interlock analyze --per-tap --csv, interlock run --from).
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "analysis/observables.hpp"
#include "io/run_file.hpp"
#include "commands/analyze.hpp"
#include "commands/measure.hpp"
#include "commands/plan.hpp"
#include "commands/run.hpp"
#include "protocol/run_plan.hpp"
#include "scene/scene.hpp"

using namespace interlock;
namespace fs = std::filesystem;

namespace {

const fs::path kSource = INTERLOCK_SOURCE_DIR;
const std::string kScene = (kSource / "tests/scenes/kill-resume.toml").string();

std::string tempFile(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests";
  fs::create_directories(dir);
  return (dir / name).string();
}

int run(const std::string& output, std::vector<std::string> overrides, const std::string& from = "",
        bool keepVelocities = false) {
  commands::RunOptions o;
  o.scenePath = kScene;
  o.output = output;
  o.force = true;
  o.overrides = std::move(overrides);
  o.from = from;
  o.keepVelocities = keepVelocities;
  o.progress = false;
  std::ostringstream out, err;
  const int code = commands::runScene(o, out, err);
  if (code != 0) ADD_FAILURE() << err.str();
  return code;
}

// A 3-tap run of the 60-grain test scene, made once per test process (CTest runs each test in a
// process of its own, in parallel: one file per process).
const std::string& shortRun() {
  static const std::string path = [] {
    const std::string p = tempFile("working-with-runs-" + std::to_string(getpid()) + ".h5");
    run(p, {"tapping.taps=3"});
    return p;
  }();
  return path;
}

std::vector<std::string> split(const std::string& text, char sep) {
  std::vector<std::string> out;
  std::string item;
  for (std::istringstream s(text); std::getline(s, item, sep);) out.push_back(item);
  return out;
}

// The number after "key": in a JSON object printed by analyze (NaN for null).
double jsonField(const std::string& json, const std::string& key) {
  const std::size_t at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) {
    ADD_FAILURE() << key << " not in " << json;
    return 0.0;
  }
  const std::string rest = json.substr(at + key.size() + 4);
  return rest.rfind("null", 0) == 0 ? std::nan("") : std::stod(rest);
}

}  // namespace

// --per-tap --csv: a header naming the columns, then one row per rest state whose values are
// the file's /taps columns (printed with 10 significant digits, so compared to 1e-9).
TEST(WorkingWithRuns, PerTapCsvHasAHeaderAndOneRowPerRestState) {
  commands::AnalyzeOptions o;
  o.file = shortRun();
  o.perTap = o.csv = true;
  std::ostringstream out, err;
  ASSERT_EQ(commands::analyzeFile(o, out, err), 0) << err.str();
  const std::vector<std::string> lines = split(out.str(), '\n');
  ASSERT_EQ(lines.size(), 5u) << out.str();
  EXPECT_EQ(lines[0], "tap,time,eta,eta_bulk,Z,C,mu_r,lambda,C_over_lambda,relax_reached_rest");
  const io::RunRecord r = io::readRun(shortRun());
  const std::vector<std::string> names = split(lines[0], ',');
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> cells = split(lines[i], ',');
    ASSERT_EQ(cells.size(), names.size());
    EXPECT_EQ(std::stod(cells[0]), static_cast<double>(i - 1));
    for (std::size_t c = 1; c < names.size(); ++c) {
      const double expected = r.taps.at(names[c]).at(i - 1), got = std::stod(cells[c]);
      if (std::isnan(expected)) EXPECT_TRUE(std::isnan(got)) << names[c];
      else EXPECT_NEAR(got, expected, 1e-9 * std::abs(expected)) << names[c] << " at rest state " << i - 1;
    }
  }
}

// --up-to T: the run as it stood after tap T. The values "at the last tap" are the file's at T
// (printed with 8 digits), and the eq. (4) fit is the fit of rest states 0..T, not of the whole
// run; beyond the file's last tap it is refused (2). Checked on a 5-tap run cut at every tap
// from 2 to 5: each cut reports the fit of its own rest states, converged or not (a short
// series that compacts faster and faster has no inverse-logarithmic fit, and which series this
// small chaotic run gives changes with the engines' last bits), and the cuts must not all report
// the same fit, or the test could not tell a cut's fit from the whole run's.
TEST(WorkingWithRuns, UpToIsTheRunAsItStoodAfterThatTap) {
  const std::string path = tempFile("working-with-runs-up-to-" + std::to_string(getpid()) + ".h5");
  ASSERT_EQ(run(path, {"tapping.taps=5"}), 0);
  const io::RunRecord r = io::readRun(path);
  auto analyze = [&](long upTo, int expectedCode) {
    commands::AnalyzeOptions o;
    o.file = path;
    o.json = true;
    o.upTo = upTo;
    std::ostringstream out, err;
    EXPECT_EQ(commands::analyzeFile(o, out, err), expectedCode) << err.str();
    return expectedCode == 0 ? out.str() : err.str();
  };
  const std::string cut = analyze(3, 0), whole = analyze(-1, 0);
  EXPECT_EQ(jsonField(cut, "taps"), 3.0);
  EXPECT_EQ(jsonField(cut, "up_to"), 3.0);
  for (const auto& [key, column] : {std::pair<std::string, std::string>{"eta_last", "eta"}, {"Z", "Z"}, {"C", "C"}})
    EXPECT_NEAR(jsonField(cut, key), r.taps.at(column)[3], 1e-7 * std::abs(r.taps.at(column)[3])) << key;
  const std::vector<double>& eta = r.taps.at("eta");
  ASSERT_EQ(eta.size(), 6u);
  std::vector<std::pair<bool, double>> fits;  // (converged, tau) of each cut
  for (long t = 2; t <= 5; ++t) {
    const analysis::CompactionFit expected = analysis::fitCompaction({eta.begin(), eta.begin() + t + 1});
    const std::string json = t == 5 ? whole : analyze(t, 0);
    const bool converged = json.find("\"fit_converged\": true") != std::string::npos;
    EXPECT_EQ(converged, expected.converged) << "up to tap " << t;
    if (converged && expected.converged) {
      EXPECT_NEAR(jsonField(json, "tau"), expected.tau, 1e-6 * expected.tau) << "up to tap " << t;
    }
    if (!converged) {
      EXPECT_TRUE(std::isnan(jsonField(json, "tau"))) << "up to tap " << t;
    }
    fits.emplace_back(expected.converged, expected.converged ? expected.tau : 0.0);
  }
  bool differ = false;
  for (const auto& f : fits)
    differ = differ || f.first != fits.back().first || std::abs(f.second - fits.back().second) > 1e-3 * std::abs(fits.back().second);
  ASSERT_TRUE(differ) << "every cut gave the whole run's fit: this run cannot tell them apart";
  EXPECT_NE(analyze(6, 2).find("holds taps 0-5"), std::string::npos);
}

// Every dataset of a run file has a `units` attribute, and the counts are integers.
TEST(WorkingWithRuns, EveryDatasetCarriesItsUnits) {
  const hid_t file = H5Fopen(shortRun().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  struct Seen {
    int datasets = 0;
    std::vector<std::string> without;
  } seen;
  H5Ovisit(
      file, H5_INDEX_NAME, H5_ITER_NATIVE,
      [](hid_t object, const char* name, const H5O_info_t* info, void* data) -> herr_t {
        auto* s = static_cast<Seen*>(data);
        if (info->type != H5O_TYPE_DATASET) return 0;
        ++s->datasets;
        if (H5Aexists_by_name(object, name, "units", H5P_DEFAULT) <= 0) s->without.push_back(name);
        return 0;
      },
      &seen);
  EXPECT_GT(seen.datasets, 30);
  EXPECT_TRUE(seen.without.empty()) << "first without units: " << seen.without.front();
  for (const char* integer : {"seed", "threads", "complete"}) {
    const hid_t a = H5Aopen(file, integer, H5P_DEFAULT);
    const hid_t type = H5Aget_type(a);
    EXPECT_EQ(H5Tget_class(type), H5T_INTEGER) << integer;
    H5Tclose(type);
    H5Aclose(a);
  }
  for (const char* integer : {"taps_done", "steps"}) {
    const hid_t a = H5Aopen_by_name(file, "/checkpoint", integer, H5P_DEFAULT, H5P_DEFAULT);
    const hid_t type = H5Aget_type(a);
    EXPECT_EQ(H5Tget_class(type), H5T_INTEGER) << integer;
    H5Tclose(type);
    H5Aclose(a);
  }
  H5Fclose(file);
}

// --from: the new run's rest state 0 is the source's last rest state (positions bit for bit,
// orientations to rounding, velocities zero), so its Z and C are the source's and its η too, to
// rounding: η integrates the child spheres' volume over height slabs, and each child's position
// carries its orientation's last bits (the engine renormalises the quaternion it loads in its
// principal frame, then again when it reports it). 1e-12 relative is ten thousand times that
// rounding and a millionth of any η a different packing could have. A scene with another grain
// count is refused (2).
TEST(WorkingWithRuns, FromStartsAtTheSourcesLastRestState) {
  const std::string next = tempFile("working-with-runs-from.h5");
  ASSERT_EQ(run(next, {"tapping.taps=1"}, shortRun()), 0);
  const io::RunRecord a = io::readRun(shortRun()), b = io::readRun(next);
  ASSERT_EQ(b.tapCount(), 2u);
  EXPECT_NEAR(b.taps.at("eta")[0], a.taps.at("eta").back(), 1e-12 * a.taps.at("eta").back());
  EXPECT_EQ(b.taps.at("Z")[0], a.taps.at("Z").back());
  EXPECT_EQ(b.taps.at("C")[0], a.taps.at("C").back());
  EXPECT_EQ(b.taps.at("steps")[0], 0.0) << "rest state 0 is measured before any step";
  const auto& start = b.snapshots.front().grains;
  const auto& end = a.checkpoint->lastRest;
  ASSERT_EQ(start.size(), end.size());
  // Positions bit for bit; orientations to rounding (the engine renormalises each quaternion).
  int moved = 0, turned = 0, moving = 0;
  for (std::size_t i = 0; i < start.size(); ++i) {
    moved += start[i].position != end[i].position;
    turned += start[i].orientation.angularDistance(end[i].orientation) > 1e-12;
    moving += start[i].velocity.norm() + start[i].angularVelocity.norm() != 0.0;
  }
  EXPECT_EQ(moved, 0);
  EXPECT_EQ(turned, 0);
  EXPECT_EQ(moving, 0);
  EXPECT_NE(b.startedFrom.find("tap 3"), std::string::npos) << b.startedFrom;

  commands::RunOptions o;
  o.scenePath = kScene;
  o.output = tempFile("working-with-runs-bad.h5");
  o.force = true;
  o.overrides = {"fill.count=59"};
  o.from = shortRun();
  o.progress = false;
  std::ostringstream out, err;
  EXPECT_EQ(commands::runScene(o, out, err), 2);
  EXPECT_NE(err.str().find("holds 60 grains"), std::string::npos) << err.str();
}

// --keep-velocities: a pile in motion (the 60-grain run's last relaxation cut 1 ms after its tap,
// so the pile still moves: its fastest point is above the scene's 0.05 m/s) restarted with its
// velocities. Cut again after one step (max_time of one dt), the restart still moves as the
// source did: its grains' mean speed within 5% of the source's (one step of gravity and contacts
// changes it by far less; the zeroed start of --from has none). Relaxed with the scene's own
// criterion, rest state 0 is reached after some steps, at rest; the file says it kept them.
TEST(WorkingWithRuns, KeepVelocitiesRelaxesAStateInMotion) {
  const std::string moving = tempFile("working-with-runs-moving.h5");
  ASSERT_EQ(run(moving, {"tapping.taps=1", "relax.max_time=0.001"}), 0);
  const io::RunRecord source = io::readRun(moving);
  ASSERT_EQ(source.taps.at("relax_reached_rest").back(), 0.0) << "the cut relaxation must leave the pile moving";
  auto meanSpeed = [](const std::vector<engine::GrainState>& grains) {
    double sum = 0.0;
    for (const auto& g : grains) sum += g.velocity.norm();
    return sum / grains.size();
  };
  const double speed = meanSpeed(source.checkpoint->lastRest);
  ASSERT_GT(speed, 0.01);

  auto restart = [&](const std::string& output, std::vector<std::string> overrides) {
    EXPECT_EQ(run(output, std::move(overrides), moving, true), 0);
    return io::readRun(output);
  };
  const double dt = source.dt;
  std::ostringstream oneStep;
  oneStep.precision(17);
  oneStep << "relax.max_time=" << 0.5 * dt;
  const io::RunRecord cut = restart(tempFile("working-with-runs-moving-cut.h5"), {"tapping.taps=0", oneStep.str()});
  ASSERT_EQ(cut.tapCount(), 1u);
  EXPECT_EQ(cut.taps.at("steps")[0], 1.0);
  EXPECT_NEAR(meanSpeed(cut.checkpoint->lastRest) / speed, 1.0, 0.05);

  const io::RunRecord relaxed = restart(tempFile("working-with-runs-moving-relaxed.h5"), {"tapping.taps=0"});
  ASSERT_EQ(relaxed.tapCount(), 1u);
  EXPECT_EQ(relaxed.taps.at("relax_reached_rest")[0], 1.0);
  EXPECT_GT(relaxed.taps.at("relax_time")[0], 0.01);  // at least the scene's min_duration
  EXPECT_GT(relaxed.taps.at("steps")[0], 100.0);
  EXPECT_NE(relaxed.startedFrom.find("velocities kept"), std::string::npos) << relaxed.startedFrom;
}

// `interlock plan --json` gives what the run then does: the same dt as the run file records,
// t_c = 10 dt at the scene's dt_fraction, and the effects the run lists.
TEST(WorkingWithRuns, PlanGivesTheRunsStepAndEffects) {
  commands::RunOptions o;
  o.scenePath = kScene;
  o.taps = 3;
  std::ostringstream out, err;
  ASSERT_EQ(commands::printPlan(o, true, false, out, err), 0) << err.str();
  const std::string json = out.str();
  auto value = [&](const std::string& key) {
    const std::size_t at = json.find("\"" + key + "\": ");
    EXPECT_NE(at, std::string::npos) << key;
    return std::stod(json.substr(at + key.size() + 4));
  };
  const io::RunRecord r = io::readRun(shortRun());
  EXPECT_NEAR(value("dt"), r.dt, 1e-9 * r.dt);
  EXPECT_NEAR(value("contact_time") / value("dt"), 12.0, 1e-6) << "kill-resume.toml: dt_fraction = 12";
  EXPECT_EQ(value("grains"), 60.0);
  EXPECT_NE(json.find("\"effects\": [\"container(cylinder, floor)\", \"gravity\", \"friction\", \"tapping\", \"fill\"]"),
            std::string::npos)
      << json << " against the run's " << r.effects;
}

// `plan --json --placement` gives another code the run's start exactly: the grains the run's
// engine is built from (protocol::plan's world, which runScene uses for a fill), every number
// to 17 digits so that it reads back bit for bit; another seed places the grains elsewhere.
TEST(WorkingWithRuns, PlanPlacementIsTheRunsStartToTheBit) {
  auto placement = [](std::uint64_t seed) {
    commands::RunOptions o;
    o.scenePath = kScene;
    o.seed = seed;
    std::ostringstream out, err;
    EXPECT_EQ(commands::printPlan(o, true, true, out, err), 0) << err.str();
    const std::string json = out.str();
    std::vector<double> numbers;
    const std::size_t at = json.find("\"placement\": {\"position\": [");
    EXPECT_NE(at, std::string::npos) << json;
    for (const char* p = json.c_str() + at + 26; *p && *p != '}'; ++p) {
      if (*p == '-' || (*p >= '0' && *p <= '9')) {
        char* end = nullptr;
        numbers.push_back(std::strtod(p, &end));
        p = end - 1;
      }
    }
    return numbers;
  };
  commands::RunOptions o;
  o.scenePath = kScene;
  o.seed = 1;
  const protocol::RunPlan plan = protocol::plan(scene::loadScene(kScene, commands::runOverrides(o)));
  const std::vector<double> numbers = placement(1);
  const std::size_t n = plan.world.grains.size();
  ASSERT_EQ(numbers.size(), 7 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const engine::GrainState& g = plan.world.grains[i];
    for (int d = 0; d < 3; ++d) EXPECT_EQ(numbers[3 * i + d], g.position[d]) << "grain " << i;
    const double q[4] = {g.orientation.w(), g.orientation.x(), g.orientation.y(), g.orientation.z()};
    for (int d = 0; d < 4; ++d) EXPECT_EQ(numbers[3 * n + 4 * i + d], q[d]) << "grain " << i;
  }
  EXPECT_NE(placement(2), numbers) << "another seed, another placement";
}

// `interlock measure` writes the child-sphere view (docs/output.md) only if the run's recorded
// scene asks for it: a run made with output.child_spheres = false stays without it (the committed
// peer runs' files are a quarter of the size), one made with the default keeps it.
TEST(WorkingWithRuns, MeasureKeepsTheRecordedChoiceOfChildSpheres) {
  for (const bool spheres : {false, true}) {
    const std::string file = tempFile("measure-spheres-" + std::to_string(spheres) + "-" + std::to_string(getpid()) + ".h5");
    ASSERT_EQ(run(file, {"tapping.taps=1", "output.snapshot_every=1",
                         std::string("output.child_spheres=") + (spheres ? "true" : "false")}), 0);
    commands::MeasureOptions o;
    o.file = file;
    std::ostringstream out, err;
    ASSERT_EQ(commands::measureRun(o, out, err), 0) << err.str();
    const io::RunRecord back = io::readRun(file);
    ASSERT_FALSE(back.snapshots.empty());
    for (const io::Snapshot& s : back.snapshots)
      EXPECT_EQ(s.childPositions.empty(), !spheres) << "child_spheres = " << spheres << ", snapshot " << s.tap;
    fs::remove(file);
  }
}

// `interlock measure` applies interlock's own observables to a file another code wrote: given a
// run whose measured columns were blanked (NaN) and whose engine is a peer's, it gives back the
// run's own η, surface height, μr, λ, mean force and C/λ exactly, and the force histograms.
TEST(WorkingWithRuns, MeasureRecomputesTheObservablesOfAPeersFile) {
  const std::string original = tempFile("measure-original-" + std::to_string(getpid()) + ".h5");
  ASSERT_EQ(run(original, {"tapping.taps=2", "output.snapshot_every=1"}), 0);
  const io::RunRecord truth = io::readRun(original);
  const std::vector<std::string> measured = {"eta", "surface_height", "mu_r", "lambda", "mean_force_over_mg",
                                             "C_over_lambda"};
  io::RunRecord peer = truth;
  peer.engine = "peer";
  for (const std::string& name : measured) {
    ASSERT_TRUE(peer.taps.count(name)) << name;
    for (double& v : peer.taps[name]) v = std::nan("");
  }
  for (io::Snapshot& s : peer.snapshots) s.histogramEdges.clear(), s.histogramDensity.clear();
  const std::string copy = tempFile("measure-peer-" + std::to_string(getpid()) + ".h5");
  io::writeRun(copy, peer);
  commands::MeasureOptions o;
  o.file = copy;
  std::ostringstream out, err;
  ASSERT_EQ(commands::measureRun(o, out, err), 0) << err.str();
  EXPECT_NE(out.str().find("3 of 3 rest states"), std::string::npos) << out.str();
  const io::RunRecord back = io::readRun(copy);
  for (const std::string& name : measured) {
    const std::vector<double>& a = truth.taps.at(name);
    const std::vector<double>& b = back.taps.at(name);
    ASSERT_EQ(a.size(), b.size()) << name;
    for (std::size_t i = 0; i < a.size(); ++i) {
      if (std::isnan(a[i])) {
        EXPECT_TRUE(std::isnan(b[i])) << name << " at rest state " << i;
      } else {
        EXPECT_EQ(a[i], b[i]) << name << " at rest state " << i;
      }
    }
  }
  ASSERT_EQ(back.snapshots.size(), truth.snapshots.size());
  for (std::size_t s = 0; s < truth.snapshots.size(); ++s)
    EXPECT_EQ(back.snapshots[s].histogramDensity, truth.snapshots[s].histogramDensity) << "snapshot " << s;
  EXPECT_EQ(back.engine, "peer");
  fs::remove(original);
  fs::remove(copy);
}
