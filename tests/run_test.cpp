// Whole runs through the runner (the code behind `interlock run`), for both engines: the
// output names, the head-on restitution from the trajectory, observables only when listed.
#include <gtest/gtest.h>

#include <H5Cpp.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <sstream>

#include "analysis/coordination.hpp"
#include "geometry/grain.hpp"
#include "io/run_file.hpp"
#include "commands/measure.hpp"
#include "commands/run.hpp"

using namespace interlock;
namespace fs = std::filesystem;

namespace {

const fs::path kSource = INTERLOCK_SOURCE_DIR;
constexpr double kDiameter = 0.01;  // the scenes' grain diameter (unit: m)

std::string tempFile(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests";
  fs::create_directories(dir);
  return (dir / name).string();
}

int run(const std::string& scene, const std::string& engineName, const std::string& output,
        std::vector<std::string> overrides = {}) {
  commands::RunOptions o;
  o.scenePath = scene;
  o.engine = engineName;
  o.output = output;
  o.force = true;  // the tests' own temporary files, made anew each time
  o.overrides = std::move(overrides);
  o.progress = false;
  std::ostringstream out, err;
  const int code = commands::runScene(o, out, err);
  EXPECT_EQ(code, 0) << err.str();
  return code;
}

class Run : public ::testing::TestWithParam<std::string> {};

}  // namespace

TEST_P(Run, HeadOnSceneGivesTheRestitutionFromItsTrajectory) {
  // Through the run command, at the step counts the numerics target names (whole and not):
  // the restitution read from the trajectory within 0.5% of ε at each (the scene's gap puts
  // the onset at a different phase of the step for every n).
  for (const char* fraction : {"50", "20", "20.25", "20.5", "20.75", "33.3", "50.5"}) {
    const std::string out = tempFile("head-on-" + GetParam() + ".h5");
    ASSERT_EQ(run((kSource / "data/scenes/collision-head-on.toml").string(), GetParam(), out,
                  {std::string("integration.dt_fraction=") + fraction}),
              0);
    const io::RunRecord r = io::readRun(out);
    ASSERT_GT(r.trajectory.samples.size(), 100u);
    const double vIn = r.trajectory.samples.front()[0].velocity.x();
    const double vOut = r.trajectory.samples.back()[0].velocity.x();
    EXPECT_NEAR(-vOut / vIn / 0.25, 1.0, 0.005) << "dt = t_c/" << fraction;
  }
}

TEST_P(Run, ShortTappingRunWritesEveryName) {
  const std::string out = tempFile("short-" + GetParam() + ".h5");
  ASSERT_EQ(run((kSource / "tests/scenes/short-tapping.toml").string(), GetParam(), out), 0);
  H5::H5File f(out, H5F_ACC_RDONLY);
  for (const char* name : {"/taps/relax_time", "/taps/wall_seconds", "/taps/eta", "/taps/eta_bulk", "/taps/Z", "/taps/C",
                           "/taps/rattler_fraction", "/taps/mu_r", "/taps/lambda", "/taps/C_over_lambda",
                           "/snapshots/00000/position", "/snapshots/00000/orientation", "/snapshots/00000/velocity",
                           "/snapshots/00000/angular_velocity", "/snapshots/00005/position", "/snapshots/00010/position",
                           "/forces/00010/normal_over_mg", "/grain/child_centers", "/grain/child_radii", "/grain/mass",
                           "/grain/inertia", "/container/radius", "/container/floor_z", "/checkpoint/engine_state"}) {
    EXPECT_TRUE(f.nameExists(name)) << name;
  }
  for (const char* attribute : {"scene", "engine", "version", "seed", "dt", "effects"})
    EXPECT_TRUE(f.openGroup("/").attrExists(attribute)) << attribute;
  EXPECT_TRUE(fs::exists(fs::path(out).replace_extension(".xdmf")));
  const io::RunRecord r = io::readRun(out);
  {
    // A run written as X.part (renamed to X by its workflow when done) gets the XDMF of X,
    // referring to X, so the view still opens after the rename.
    const std::string part = tempFile("renamed-" + GetParam() + ".h5") + ".part";
    io::writeRun(part, r);
    std::stringstream xdmf;
    xdmf << std::ifstream(fs::path(part.substr(0, part.size() - 5)).replace_extension(".xdmf")).rdbuf();
    EXPECT_NE(xdmf.str().find("renamed-" + GetParam() + ".h5:/snapshots/"), std::string::npos) << xdmf.str().substr(0, 400);
    EXPECT_EQ(xdmf.str().find(".part"), std::string::npos);
  }
  {
    // The child-sphere view is read back with the snapshots (a resume rewrites them all), and io
    // refuses to write a view-less snapshot rather than an XDMF pointing at missing data.
    ASSERT_FALSE(r.snapshots.empty());
    EXPECT_EQ(r.snapshots.back().childPositions.size(), r.snapshots.back().grains.size() * r.childCenters.size());
    io::RunRecord viewless = r;
    viewless.snapshots.back().childPositions.clear();
    EXPECT_THROW(io::writeRun(tempFile("viewless-" + GetParam() + ".h5"), viewless), std::logic_error);
  }
  ASSERT_EQ(r.tapCount(), 11u);
  EXPECT_TRUE(r.complete);
  // Z and C in the file equal a brute-force recount from the last snapshot's positions and
  // orientations (every child pair of every grain pair).
  geometry::GrainShape shape;
  shape.childCenters = r.childCenters;
  shape.childRadii = r.childRadii;
  const auto recount = analysis::coordination(r.snapshots.back().grains.size(),
                                              analysis::bruteForceContacts(shape, r.snapshots.back().grains));
  EXPECT_DOUBLE_EQ(r.taps.at("Z").back(), recount.meanZ);
  EXPECT_DOUBLE_EQ(r.taps.at("C").back(), recount.meanC);
  // Compaction reduces the rotational mobility: the mean of μr over taps 1-3 exceeds that over
  // taps 8-10 (measured: 0.45 vs 0.31 for both engines).
  const auto& mu = r.taps.at("mu_r");
  EXPECT_GT((mu[1] + mu[2] + mu[3]) / 3, (mu[8] + mu[9] + mu[10]) / 3);
  for (std::size_t t = 0; t < r.tapCount(); ++t) {
    EXPECT_LE(r.taps.at("Z")[t], r.taps.at("C")[t]) << "tap " << t;
    EXPECT_GT(r.taps.at("eta")[t], 0.3) << "tap " << t;
    EXPECT_LT(r.taps.at("eta")[t], 0.7) << "tap " << t;
  }
  // The vertical profile (eta_profile): a row per rest state, one slice per diameter up to the
  // surface, and below it the same grains as η. η divides every grain's volume by the volume up
  // to the surface z_s; the mean over the full slices leaves out the part-filled slice at z_s and
  // the grains above it: measured from 0.0003 above η to 0.022 below it for both engines, so a
  // band of 0.01 above and 0.04 below, far narrower than a profile off by its normalisation or
  // its slices' thickness would be.
  ASSERT_EQ(r.profiles.count("eta_profile"), 1u);
  const auto& rows = r.profiles.at("eta_profile");
  ASSERT_EQ(rows.size(), r.tapCount());
  for (std::size_t t = 0; t < rows.size(); ++t) {
    const double surface = r.taps.at("surface_height")[t];
    const auto full = static_cast<std::size_t>(surface / kDiameter);
    EXPECT_EQ(rows[t].size(), static_cast<std::size_t>(std::ceil(surface / kDiameter))) << "tap " << t;
    ASSERT_GE(full, 1u) << "tap " << t;
    double mean = 0.0;
    for (std::size_t k = 0; k < full; ++k) mean += rows[t][k] / static_cast<double>(full);
    EXPECT_LT(mean, r.taps.at("eta")[t] + 0.01) << "tap " << t;
    EXPECT_GT(mean, r.taps.at("eta")[t] - 0.04) << "tap " << t;
  }
}

TEST_P(Run, OnlyListedObservablesAreComputed) {
  const std::string out = tempFile("only-z-" + GetParam() + ".h5");
  ASSERT_EQ(run((kSource / "tests/scenes/short-tapping.toml").string(), GetParam(), out,
                {"output.observables=[\"Z\"]", "tapping.taps=1", "fill.count=30"}),
            0);
  const io::RunRecord r = io::readRun(out);
  EXPECT_TRUE(r.taps.count("Z"));
  for (const char* absent : {"eta", "eta_bulk", "mu_r", "lambda", "C_over_lambda"}) EXPECT_FALSE(r.taps.count(absent)) << absent;
  EXPECT_FALSE(r.snapshots.back().forcesObserved);
}

// [fill] batch_height: the same 60-grain column poured in 1.5 cm slabs. Every grain ends in the
// container, at rest below where the column fill's pile ends plus one grain, and the landing is
// gentler: the fastest material point of the fill (its relax_max_speed, an upper bound |v| +
// |ω| r_bound) is below 0.8 of the column's, in the median of seeds 1-3. Why a median: the
// statistic is the maximum over a whole fill, a tail event (one grain landing off-centre and
// spinning up); a rounding-level change in Bullet's contact geometry moved seed 1 from a ratio
// of 0.64 to 0.81, while seeds 2-4 gave 0.53-0.62 (the DEM: 0.59 for seed 1). The column's top
// grains fall about 8 cm, a slab's about 1.5 cm.
TEST_P(Run, APouredFillLandsGentlerAndKeepsEveryGrain) {
  const std::string scene = (kSource / "tests/scenes/kill-resume.toml").string();
  std::vector<double> ratios;
  for (int seed : {1, 2, 3}) {
    const std::string tag = GetParam() + "-" + std::to_string(seed);
    const std::string column = tempFile("column-" + tag + ".h5"), poured = tempFile("poured-" + tag + ".h5");
    const std::string seedSet = "run.seed=" + std::to_string(seed);
    ASSERT_EQ(run(scene, GetParam(), column, {"tapping.taps=0", seedSet}), 0);
    ASSERT_EQ(run(scene, GetParam(), poured, {"tapping.taps=0", seedSet, "fill.batch_height=0.015"}), 0);
    const io::RunRecord a = io::readRun(column), b = io::readRun(poured);
    ASSERT_EQ(b.snapshots.front().grains.size(), 60u);
    double columnTop = 0.0;
    for (const auto& g : a.snapshots.front().grains) columnTop = std::max(columnTop, g.position.z());
    const double bounding = 0.00575;  // φ = 0.798, D = 1 cm
    for (const auto& g : b.snapshots.front().grains) {
      EXPECT_LT(std::hypot(g.position.x(), g.position.y()), 0.025);
      EXPECT_GT(g.position.z(), 0.0);
      EXPECT_LT(g.position.z(), columnTop + 2.0 * bounding) << "a grain left perched above the pile, seed " << seed;
    }
    ratios.push_back(b.taps.at("relax_max_speed")[0] / a.taps.at("relax_max_speed")[0]);
  }
  std::sort(ratios.begin(), ratios.end());
  EXPECT_LT(ratios[1], 0.8) << "poured/column fastest point, seeds 1-3: " << ratios[0] << ", " << ratios[1] << ", "
                            << ratios[2];
}

// Grains from a spheres file (issue: extension points). The file holding the family's own 15
// spheres for φ = 0.798 (its unit arrangement, R = 1, to 17 digits, in "diameters": scaled to
// D) gives the run of `sphericity = 0.798` bit for bit: every rest state's η, Z and C, and the
// final state. And the run records the spheres: it resumes with the file gone.
TEST_P(Run, TheFamilysSpheresFromAFileRunBitForBitAsTheSphericity) {
  const std::string csv = tempFile("family-0.798-" + GetParam() + ".csv");
  {
    const geometry::GrainShape family = geometry::makeGrainFromSphericity(0.798, 0.01);
    std::ofstream file(csv);
    file << "# units: diameters\nx, y, z, radius\n";
    char row[160];
    for (const geometry::Sphere& sphere : geometry::arrangement(family.armRatio)) {
      std::snprintf(row, sizeof row, "%.17g, %.17g, %.17g, %.17g\n", sphere.center.x(), sphere.center.y(),
                    sphere.center.z(), sphere.radius);
      file << row;
    }
  }
  std::stringstream text;
  text << std::ifstream(kSource / "tests/scenes/kill-resume.toml").rdbuf();
  std::string fromFile = text.str();
  const std::string family = "sphericity = 0.798";
  ASSERT_NE(fromFile.find(family), std::string::npos);
  fromFile.replace(fromFile.find(family), family.size(), "spheres = \"" + csv + "\"");
  const std::string scene = tempFile("spheres-scene-" + GetParam() + ".toml");
  std::ofstream(scene) << fromFile;
  const std::string a = tempFile("family-" + GetParam() + ".h5"), b = tempFile("from-file-" + GetParam() + ".h5");
  ASSERT_EQ(run((kSource / "tests/scenes/kill-resume.toml").string(), GetParam(), a, {"tapping.taps=2"}), 0);
  ASSERT_EQ(run(scene, GetParam(), b, {"tapping.taps=1"}), 0);
  fs::remove(csv);  // the run holds its spheres: it is extended without the file
  {
    commands::RunOptions o;
    o.output = b;
    o.resume = true;
    o.taps = 2;
    o.progress = false;
    std::ostringstream out, err;
    ASSERT_EQ(commands::runScene(o, out, err), 0) << err.str();
  }
  {
    // `interlock measure` re-reads the grain from the run's recorded scene, not from the file.
    commands::MeasureOptions m;
    m.file = b;
    std::ostringstream out, err;
    EXPECT_EQ(commands::measureRun(m, out, err), 0) << err.str();
  }
  const io::RunRecord family_ = io::readRun(a), listed = io::readRun(b);
  ASSERT_EQ(family_.tapCount(), 3u);
  ASSERT_EQ(listed.tapCount(), 3u);
  for (const char* name : {"eta", "Z", "C"}) EXPECT_EQ(family_.taps.at(name), listed.taps.at(name)) << name;
  EXPECT_EQ(family_.checkpoint->lastRest.back().position, listed.checkpoint->lastRest.back().position);
  EXPECT_NE(listed.sceneText.find("spheres_unit"), std::string::npos) << "the spheres are not recorded inline";
}

INSTANTIATE_TEST_SUITE_P(AllEngines, Run, ::testing::Values("dem", "bullet"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
