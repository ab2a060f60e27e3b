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

TEST(LammpsExport, TheDeckRunsInLammpsAndRecordsEveryRestState) {
  if (std::system("command -v lmp > /dev/null 2>&1") != 0) GTEST_SKIP() << "Debian's lammps is not installed";
  const fs::path dir = fs::temp_directory_path() / "interlock-tests" / "export-lammps";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path scene = dir / "small.toml";
  std::ofstream(scene) << "[grain]\nsphericity = 0.798\n[fill]\ncount = 20\n[container]\nradius = 0.02\n[gravity]\n"
                          "[friction]\n[tapping]\ntaps = 2\n[relax]\nkinetic_energy = 1e-6\nmax_speed = 0.05\n"
                          "min_duration = 0.01\nmax_time = 0.5\n";
  commands::RunOptions o;
  o.scenePath = scene.string();
  std::ostringstream out, err;
  ASSERT_EQ(commands::exportLammps(o, (dir / "deck").string(), out, err), 0) << err.str();
  const std::string command = "cd " + (dir / "deck").string() + " && lmp -in in.interlock -log log.lammps -screen none";
  ASSERT_EQ(std::system(command.c_str()), 0) << "LAMMPS failed: " << (dir / "deck" / "log.lammps");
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
  const fs::path dir = fs::temp_directory_path() / "interlock-tests" / "export-from";
  fs::remove_all(dir);
  commands::RunOptions o;
  o.scenePath = std::string(INTERLOCK_SOURCE_DIR) + "/data/scenes/paper.toml";
  o.from = std::string(INTERLOCK_SOURCE_DIR) + "/data/packings/settled-phi0.798-n1000.h5";
  o.overrides = {"grain.sphericity=0.798"};
  std::ostringstream out, err;
  ASSERT_EQ(commands::exportLammps(o, dir.string(), out, err), 0) << err.str();
  std::stringstream deck, data;
  deck << std::ifstream(dir / "in.interlock").rdbuf();
  data << std::ifstream(dir / "grains.data").rdbuf();
  EXPECT_NE(deck.str().find("Rest state 0: the stored packing"), std::string::npos);
  EXPECT_EQ(deck.str().find("# The fill: the column falls"), std::string::npos);
  EXPECT_NE(data.str().find("the packing " + o.from), std::string::npos);
  EXPECT_NE(data.str().find("15000 atoms"), std::string::npos);  // 1000 grains of 15 children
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
