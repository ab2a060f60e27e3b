#pragma once
// `interlock export lammps SCENE -o DIR`: the scene's protocol as a LAMMPS input deck (Debian
// `lammps`, packages GRANULAR and RIGID), to run the same physics in an independent code or on
// a cluster (MPI). docs/lammps.md says what is the same and what is not.

#include <iosfwd>
#include <string>
#include <vector>

#include "commands/run.hpp"

namespace interlock::commands {

/// One tap in the container's frame as the deck runs it: phases of `steps` steps, each with the
/// gravity magnitude g - A w^2 sin(w (t - t0)) + impulse (unit: m/s^2; along -z), where the
/// first and last step carry the container's start and stop as the impulses +A w/dt and
/// -A w/dt (the grains' velocity jumps -A w and +A w relative to the container). Each phase is
/// one LAMMPS `run`, whose setup evaluates the force at the phase's first time.
struct TapPhase {
  long steps = 0;
  double impulse = 0.0;  ///< (unit: m/s^2)
};
std::vector<TapPhase> lammpsTapPhases(double amplitude, double omega, long stepsPerTap, double dt);

/// Writes DIR/in.interlock (the deck), DIR/relax.lmp (the relaxation it includes after the fill
/// and each tap), DIR/rest_state.lmp (what each rest state records), DIR/grains.data (every child sphere of the initial placement), DIR/bodies.txt
/// (each grain's exact union mass, centre and inertia, `fix rigid/small ... infile`) and
/// DIR/README.md. Uses the scene, --set and --seed of `options`. `stepStudy` (optional): the
/// TOML file of LAMMPS's own step study (validation/lammps_step.py: `fraction`, `evidence`), whose
/// step the deck takes (integration.dt_fraction) and whose evidence its header prints. Exit codes
/// as runScene (2: a bad scene, study or a scene LAMMPS cannot run as given; 4: DIR cannot be written).
int exportLammps(const RunOptions& options, const std::string& directory, std::ostream& out, std::ostream& err,
                 const std::string& stepStudy = "");

}  // namespace interlock::commands
