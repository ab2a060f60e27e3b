// `interlock export lammps` (issue: the friction law checked by an independent code): the tap as
// the deck runs it is the paper's z = A sin(wt) (a closed form, no LAMMPS needed), the deck runs
// in LAMMPS to its last rest state (where Debian's `lammps` is installed), and scenes LAMMPS
// cannot run as given are refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "commands/export_lammps.hpp"
#include "commands/run.hpp"
#include "io/run_file.hpp"

using namespace interlock;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A grain in free flight through one tap, stepped as LAMMPS steps it (velocity Verlet; each
// phase a `run` whose setup evaluates the force at its first time) in the container's frame with
// the deck's gravity. Returns the largest |z' + A sin(w t) - z_lab| over the steps (z_lab the
// free fall -g t^2/2 in the lab frame) and the relative velocity's error at the end (the
// container is then at rest, so it must be the lab's, -g T).
struct FlightError {
  double position = 0.0, endVelocity = 0.0, dt = 0.0;
};
FlightError freeFlight(double dt) {
  const double g = 9.81, omega = 2 * kPi * 25, gamma = 4.0, amplitude = gamma * g / (omega * omega);
  const long steps = std::lround(2 * kPi / omega / dt);
  double t = 0.0, z = 0.0, v = 0.0;
  FlightError e;
  e.dt = dt;
  for (const commands::TapPhase& phase : commands::lammpsTapPhases(amplitude, omega, steps, dt)) {
    auto acceleration = [&](double time) {
      return -(g - amplitude * omega * omega * std::sin(omega * time) + phase.impulse);
    };
    double a = acceleration(t);
    for (long s = 0; s < phase.steps; ++s) {
      v += 0.5 * dt * a;
      z += dt * v;
      t += dt;
      a = acceleration(t);
      v += 0.5 * dt * a;
      e.position = std::max(e.position, std::abs(z + amplitude * std::sin(omega * t) - (-0.5 * g * t * t)));
    }
  }
  e.endVelocity = std::abs(v - (-g * t));
  return e;
}

bool haveLammps() { return std::system("command -v lmp > /dev/null 2>&1") == 0; }

// An empty directory of its own under the temporary one.
fs::path freshDirectory(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string readText(const fs::path& path) {
  std::stringstream text;
  text << std::ifstream(path).rdbuf();
  return text.str();
}

// LAMMPS on DECK/INPUT, its log in DECK/log.lammps: whether it ran to the end.
bool runLammps(const fs::path& deck, const std::string& input) {
  const std::string command = "cd " + deck.string() + " && lmp -in " + input + " -log log.lammps -screen none";
  return std::system(command.c_str()) == 0;
}

// A flat triangle of three overlapping spheres (D = 1 cm): it lies on all three, and neither
// rolls nor tips under a push or a tap (tipping needs mu above the ratio of its inradius to the
// centres' height, 0.55).
constexpr const char* kTriangle =
    "[grain]\nspheres = [[0.55, 0, 0, 0.5], [-0.275, 0.476314, 0, 0.5], [-0.275, -0.476314, 0, 0.5]]\n"
    "spheres_unit = \"diameters\"\ndiameter = 0.01\n";

}  // namespace

TEST(LammpsExport, TheTapIsThePapersSinusoidInTheContainersFrame) {
  // At the scene's step (t_c/10 of the paper's grain, about 6 us) the container-frame flight plus
  // A sin(wt) is the lab's free fall to within the impulses' one-step lag, A w dt (0.39 m/s x dt:
  // 2e-4 D at 6 us), and the error halves with the step: first order, from the two jumps only.
  // The end velocity is the lab's to the rounding of the sinusoid's sum over a whole period.
  const double g = 9.81, omega = 2 * kPi * 25, amplitude = 4 * g / (omega * omega);
  const FlightError coarse = freeFlight(6e-6), fine = freeFlight(3e-6);
  EXPECT_LT(coarse.position, 1.05 * amplitude * omega * coarse.dt);
  EXPECT_NEAR(fine.position / coarse.position, 0.5, 0.05);
  EXPECT_LT(coarse.endVelocity, 1e-3 * amplitude * omega);
  // Against a tap that moved the container by A(1 - cos wt) (LAMMPS's wiggle) the position error
  // would be of the order of A itself: 2.5e-3 of it is 1000 times what is seen here.
  EXPECT_LT(coarse.position, 2.5e-3 * amplitude);
}

TEST(LammpsExport, InLammpsTheDecksTapMovesTheContainerAsASinusoid) {
  // The deck itself run in LAMMPS through one tap: a grain resting on the floor, the floor
  // removed as the tap begins, falls freely in the lab, so its height in the deck's frame plus
  // the container's A sin(w t) must be the free fall -g t^2 / 2 at every step, to the one-step
  // lag of the impulses (A w dt, as the closed-form test above bounds it), and its velocity at
  // the end, the container at rest again, the lab's -g T. Half an impulse (the deck once had its
  // forces after fix rigid/small, which then misses them at a run's first half-step) would leave
  // the container moving at A w / 2 after the start: an error of A w t / 2, 80 times the bound.
  if (!haveLammps()) GTEST_SKIP() << "Debian's lammps is not installed";
  const fs::path dir = freshDirectory("export-tap");
  const fs::path scene = dir / "triangle.toml";
  std::ofstream(scene) << kTriangle << "[fill]\ncount = 1\n[container]\nradius = 0.05\n"
                          "[gravity]\nacceleration = 9.81\n[friction]\n[tapping]\ntaps = 1\ngamma = 4.0\nfrequency = 25.0\n"
                          "[relax]\nkinetic_energy = 1e-12\nmax_speed = 1e-4\nmin_duration = 0.01\nmax_time = 1.0\n";
  commands::RunOptions o;
  o.scenePath = scene.string();
  std::ostringstream out, err;
  ASSERT_EQ(commands::exportLammps(o, (dir / "deck").string(), out, err), 0) << err.str();
  std::string text = readText(dir / "deck" / "in.interlock");
  const std::string tapStart = "variable t0 equal $(time)\n";
  const std::size_t at = text.find(tapStart);
  ASSERT_NE(at, std::string::npos);
  text.insert(at + tapStart.size(), "  unfix floor\n  variable z0 equal $(xcm(all,z))\n"
                                    "  fix track all print 1 \"$(time-v_t0) $(xcm(all,z)-v_z0) $(vcm(all,z))\" file tap.txt screen no\n");
  const std::string tapEnd = "  variable rest_index equal ${tap}\n";
  const std::size_t end = text.find(tapEnd);
  ASSERT_NE(end, std::string::npos);
  text.insert(end, "  unfix track\n  quit\n");  // the grain, without a floor, would fall through max_time
  std::ofstream(dir / "deck" / "in.tap") << text;
  ASSERT_TRUE(runLammps(dir / "deck", "in.tap")) << "LAMMPS failed: " << (dir / "deck" / "log.lammps");

  const double g = 9.81, omega = 2 * kPi * 25, amplitude = 4 * g / (omega * omega), period = 2 * kPi / omega;
  std::ifstream tap(dir / "deck" / "tap.txt");
  std::string line;
  std::getline(tap, line);  // fix print's header
  double worst = 0.0, endTime = 0.0, endVelocity = 0.0, dt = 0.0, previous = 0.0;
  long rows = 0;
  for (double t, z, v; tap >> t >> z >> v;) {
    if (dt > 0.0 && t > period + 0.5 * dt) break;  // the tap's whole steps end within dt/2 of the period
    if (rows++ == 1) dt = t - previous;
    previous = t;
    worst = std::max(worst, std::abs(z + amplitude * std::sin(omega * t) + 0.5 * g * t * t));
    endTime = t, endVelocity = v;
  }
  ASSERT_GT(rows, 100);
  EXPECT_NEAR(endTime, period, 0.5 * dt);
  EXPECT_LT(worst, 1.05 * amplitude * omega * dt);
  EXPECT_NEAR(endVelocity, -g * endTime, 1e-3 * amplitude * omega);
}

TEST(LammpsExport, TheDeckRunsInLammpsAndRecordsEveryRestState) {
  if (!haveLammps()) GTEST_SKIP() << "Debian's lammps is not installed";
  const fs::path dir = freshDirectory("export-lammps");
  const fs::path scene = dir / "small.toml";
  std::ofstream(scene) << "[grain]\nsphericity = 0.798\n[fill]\ncount = 20\n[container]\nradius = 0.02\n[gravity]\n"
                          "[friction]\n[tapping]\ntaps = 2\n[relax]\nkinetic_energy = 1e-6\nmax_speed = 0.05\n"
                          "min_duration = 0.01\nmax_time = 0.5\n";
  commands::RunOptions o;
  o.scenePath = scene.string();
  std::ostringstream out, err;
  ASSERT_EQ(commands::exportLammps(o, (dir / "deck").string(), out, err), 0) << err.str();
  ASSERT_TRUE(runLammps(dir / "deck", "in.interlock")) << "LAMMPS failed: " << (dir / "deck" / "log.lammps");
  std::ifstream rest(dir / "deck" / "rest.txt");
  std::string line;
  std::getline(rest, line);  // the header
  int states = 0;
  while (std::getline(rest, line)) {
    std::istringstream row(line);
    int index = -1, atRest = -1;
    double time = 0.0, relaxation = 0.0;
    row >> index >> time >> relaxation >> atRest;
    EXPECT_EQ(index, states);
    EXPECT_EQ(atRest, 1) << "rest state " << index << " did not reach rest";
    EXPECT_GT(relaxation, 0.0);
    EXPECT_TRUE(fs::exists(dir / "deck" / "rest" / ("children." + std::to_string(index))));
    EXPECT_TRUE(fs::exists(dir / "deck" / "rest" / ("contacts." + std::to_string(index))));
    ++states;
  }
  EXPECT_EQ(states, 3);  // after the fill and after each of the two taps
}

TEST(LammpsExport, FromAStoredPackingTheDeckStartsWithItsRestState) {
  // The stored packing's grains (not the fill's column) are the deck's atoms, and rest state 0 is
  // that packing as it is: the fill's relaxation is not included.
  const fs::path dir = freshDirectory("export-from");
  commands::RunOptions o;
  o.scenePath = std::string(INTERLOCK_SOURCE_DIR) + "/data/scenes/paper.toml";
  o.from = std::string(INTERLOCK_SOURCE_DIR) + "/data/packings/settled-phi0.798-n1000.h5";
  o.overrides = {"grain.sphericity=0.798"};
  std::ostringstream out, err;
  ASSERT_EQ(commands::exportLammps(o, dir.string(), out, err), 0) << err.str();
  const std::string deck = readText(dir / "in.interlock"), data = readText(dir / "grains.data");
  EXPECT_NE(deck.find("Rest state 0: the stored packing"), std::string::npos);
  EXPECT_EQ(deck.find("# The fill: the column falls"), std::string::npos);
  EXPECT_NE(data.find("the packing " + o.from), std::string::npos);
  EXPECT_NE(data.find("15000 atoms"), std::string::npos);  // 1000 grains of 15 children
}

TEST(LammpsExport, ScenesLammpsCannotRunAsGivenAreRefused) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests";
  fs::create_directories(dir);
  const fs::path scene = dir / "export-clamped.toml";
  std::ofstream(scene) << "[fill]\ncount = 5\n[container]\n[gravity]\n[contact]\nclamp_attractive = true\n";
  commands::RunOptions o;
  o.scenePath = scene.string();
  std::ostringstream out, err;
  EXPECT_EQ(commands::exportLammps(o, (dir / "export-clamped").string(), out, err), 2);
  EXPECT_NE(err.str().find("clamp_attractive"), std::string::npos) << err.str();
}

TEST(LammpsExport, AGrainSlidingOnTheFloorDeceleratesAtMuGInLammps) {
  // The deck's law on the floor (fix wall/gran hooke, its tangential coefficient the scene's k_t
  // per unit mass): a grain at rest on the floor, set sliding at v0 = 0.5 m/s towards the axis,
  // decelerates at mu g until it stops (v0 / (mu g) = 0.127 s, 3.2 cm in a cylinder of radius
  // 5 cm), for the Coulomb bound caps the viscous force (k_t v_t = 20 N s/m x 0.5 m/s against
  // mu m g = 5e-3 N). The grain is a flat triangle of three overlapping spheres, which lies on
  // all three and neither rolls nor tips (tipping needs mu above the ratio of its inradius to
  // the centres' height, 0.55 here: mu = 0.4). Both engines pass the same closed form
  // (engine_physics_test, AboveTheCoulombBoundEitherModelSlidesAtTheCoulombAcceleration).
  if (!haveLammps()) GTEST_SKIP() << "Debian's lammps is not installed";
  const fs::path dir = freshDirectory("export-slide");
  const fs::path scene = dir / "triangle.toml";
  const double mu = 0.4, g = 9.81, v0 = 0.5;
  std::ofstream(scene) << kTriangle << "[fill]\ncount = 1\n[container]\nradius = 0.05\n"
                          "[gravity]\nacceleration = 9.81\n[friction]\ncoefficient = 0.4\ntangential_damping = 20.0\n"
                          "walls = true\n[relax]\nkinetic_energy = 1e-12\nmax_speed = 1e-4\nmin_duration = 0.01\nmax_time = 1.0\n";
  commands::RunOptions o;
  o.scenePath = scene.string();
  std::ostringstream out, err;
  ASSERT_EQ(commands::exportLammps(o, (dir / "deck").string(), out, err), 0) << err.str();
  // After the fill's rest state: one step's impulse v0/dt towards the axis on every child (a
  // uniform acceleration: no torque; a fix defined before fix rigid/small, as the deck's own
  // forces are), then the slide, the centre's velocity along the push printed every 0.015 s.
  std::string text = readText(dir / "deck" / "in.interlock");
  const std::size_t rigid = text.find("fix rigid all rigid/small");
  ASSERT_NE(rigid, std::string::npos);
  text.insert(rigid, "variable push equal 0\nvariable px equal 1\nvariable py equal 0\n"
                     "fix push all gravity v_push vector v_px v_py 0\n");
  std::ofstream(dir / "deck" / "in.slide")
      << text << "\nvariable r equal $(sqrt(xcm(all,x)^2+xcm(all,y)^2))\n"
      << "variable px equal $(-xcm(all,x)/v_r)\nvariable py equal $(-xcm(all,y)/v_r)\nvariable t0 equal $(time)\n"
      << "variable push equal " << v0 << "/dt\nrun 1\nvariable push equal 0\n"
      << "variable v equal vcm(all,x)*v_px+vcm(all,y)*v_py\nvariable every equal round(0.015/dt)\n"
      << "fix slide all print ${every} \"$(time-v_t0) ${v}\" file slide.txt screen no\nrun $(6*v_every)\n";
  ASSERT_TRUE(runLammps(dir / "deck", "in.slide")) << "LAMMPS failed: " << (dir / "deck" / "log.lammps");
  std::ifstream rest(dir / "deck" / "rest.txt");
  std::string line;
  std::getline(rest, line);  // the header
  int index = -1, atRest = -1;
  double time = 0.0, relaxation = 0.0;
  rest >> index >> time >> relaxation >> atRest;
  ASSERT_EQ(atRest, 1) << "the triangle did not come to rest on the floor";
  std::ifstream slide(dir / "deck" / "slide.txt");
  std::getline(slide, line);  // fix print's header
  int samples = 0;
  for (double t, v; slide >> t >> v; ++samples) {
    // v0 - mu g t at every sample, to 1% of v0 (the impulse's one step and the floor contacts'
    // settling are 1e-5 s and their k_n vibration: 2.3e-5 of v0 at every sample, measured); the law as the engines have it
    // would give the same line (k_t alone, uncapped, would stop it within 0.1 ms: m / (3 k_t) = 2e-5 s).
    EXPECT_NEAR(v, v0 - mu * g * t, 0.01 * v0) << "at " << t << " s after the push";
  }
  EXPECT_EQ(samples, 6);
}

TEST(LammpsExport, AStateInMotionStartsWithItsVelocitiesAndRelaxes) {
  // --from a pile in motion with --keep-velocities (the 60-grain test run's relaxation cut 1 ms
  // after its tap): every body's velocity and angular momentum I omega in bodies.txt are the
  // stored state's (to the 17 digits written), and rest state 0 is a relaxation, not the state as
  // it is. Where LAMMPS is installed the deck relaxes it to rest after some time.
  const fs::path dir = freshDirectory("export-moving");
  const std::string scene = std::string(INTERLOCK_SOURCE_DIR) + "/tests/scenes/kill-resume.toml";
  commands::RunOptions r;
  r.scenePath = scene;
  r.output = (dir / "moving.h5").string();
  r.overrides = {"tapping.taps=1", "relax.max_time=0.001"};
  r.progress = false;
  std::ostringstream out, err;
  ASSERT_EQ(commands::runScene(r, out, err), 0) << err.str();
  const io::RunRecord moving = io::readRun(r.output);
  ASSERT_EQ(moving.taps.at("relax_reached_rest").back(), 0.0);

  commands::RunOptions o;
  o.scenePath = scene;
  o.from = r.output;
  o.keepVelocities = true;
  o.taps = 0;  // the relaxation alone
  ASSERT_EQ(commands::exportLammps(o, (dir / "deck").string(), out, err), 0) << err.str();
  std::ifstream bodies(dir / "deck" / "bodies.txt");
  std::string line;
  std::getline(bodies, line);  // the header
  std::getline(bodies, line);  // the count
  const auto& grains = moving.checkpoint->lastRest;
  const Eigen::Matrix3d inertiaBody = moving.inertia;
  int rows = 0;
  double worst = 0.0, scale = 0.0;
  while (std::getline(bodies, line)) {
    std::istringstream row(line);
    std::vector<double> v(20);
    for (double& x : v) row >> x;
    const engine::GrainState& g = grains.at(rows++);
    const Eigen::Matrix3d R = g.orientation.normalized().toRotationMatrix();
    const Eigen::Vector3d L = R * inertiaBody * R.transpose() * g.angularVelocity;
    for (int c = 0; c < 3; ++c) {
      worst = std::max({worst, std::abs(v[11 + c] - g.velocity[c]), std::abs(v[14 + c] - L[c]) / L.norm() * g.velocity.norm()});
      scale = std::max(scale, g.velocity.norm());
    }
  }
  EXPECT_EQ(rows, 60);
  EXPECT_GT(scale, 0.01);                // the pile moves
  EXPECT_LT(worst, 1e-12 * scale);       // and the deck starts with its motion
  EXPECT_NE(readText(dir / "deck" / "in.interlock").find("in motion (bodies.txt), relaxed to rest"), std::string::npos);

  if (!haveLammps()) GTEST_SKIP() << "Debian's lammps is not installed";
  ASSERT_TRUE(runLammps(dir / "deck", "in.interlock")) << "LAMMPS failed: " << (dir / "deck" / "log.lammps");
  std::ifstream rest(dir / "deck" / "rest.txt");
  std::getline(rest, line);  // the header
  ASSERT_TRUE(std::getline(rest, line));
  std::istringstream first(line);
  int index = -1, atRest = -1;
  double time = 0.0, relaxation = 0.0;
  first >> index >> time >> relaxation >> atRest;
  EXPECT_EQ(index, 0);
  EXPECT_EQ(atRest, 1);
  EXPECT_GT(relaxation, 0.01);  // at least the scene's min_duration
  EXPECT_FALSE(std::getline(rest, line)) << "no taps asked for, no more rest states: " << line;
}

TEST(LammpsExport, AStepStudySetsTheStepAndItsEvidenceIsInTheDeck) {
  // --step-study FILE (validation/lammps_step.py's verdict): the deck runs at dt = t_c / fraction
  // and its header prints the evidence lines; a study beside a --set of the step, a fraction
  // below 1 and a missing key are refused (2) naming the file and key.
  const fs::path dir = freshDirectory("export-step");
  const fs::path scene = dir / "small.toml";
  std::ofstream(scene) << "[grain]\nsphericity = 0.798\n[fill]\ncount = 5\n[container]\nradius = 0.02\n[gravity]\n"
                          "[friction]\n[tapping]\ntaps = 1\n";
  const fs::path study = dir / "step.toml";
  std::ofstream(study) << "fraction = 40\nevidence = [\"LAMMPS t_c/40 against t_c/80: converged (made up)\"]\n";
  commands::RunOptions o;
  o.scenePath = scene.string();
  std::ostringstream out, err;
  ASSERT_EQ(commands::exportLammps(o, (dir / "deck").string(), out, err, study.string()), 0) << err.str();
  const std::string text = readText(dir / "deck" / "in.interlock");
  EXPECT_NE(text.find("#   LAMMPS t_c/40 against t_c/80: converged (made up)"), std::string::npos);
  // The step: `timestep` against the header's t_c.
  const std::size_t tc = text.find("(t_c = "), step = text.find("\ntimestep ");
  ASSERT_NE(tc, std::string::npos);
  ASSERT_NE(step, std::string::npos);
  const double contactTime = std::stod(text.substr(tc + 7)), dt = std::stod(text.substr(step + 10));
  EXPECT_NEAR(contactTime / dt, 40.0, 1e-9);

  o.overrides = {"integration.dt_fraction=20"};
  EXPECT_EQ(commands::exportLammps(o, (dir / "deck2").string(), out, err, study.string()), 2);
  EXPECT_NE(err.str().find("give one"), std::string::npos) << err.str();
  o.overrides.clear();
  std::ofstream(study) << "fraction = 0.5\n";
  std::ostringstream err2;
  EXPECT_EQ(commands::exportLammps(o, (dir / "deck3").string(), out, err2, study.string()), 2);
  EXPECT_NE(err2.str().find("key 'fraction'"), std::string::npos) << err2.str();
  std::ofstream(study) << "evidence = []\n";
  std::ostringstream err3;
  EXPECT_EQ(commands::exportLammps(o, (dir / "deck4").string(), out, err3, study.string()), 2);
  EXPECT_NE(err3.str().find("step.toml: key 'fraction'"), std::string::npos) << err3.str();
}
