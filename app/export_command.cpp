// `interlock export lammps`: parse the command line and call the deck's writer.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/export_lammps.hpp"

namespace interlock::app {

void registerExport(CLI::App& app) {
  auto options = std::make_shared<commands::RunOptions>();
  auto directory = std::make_shared<std::string>();
  auto stepStudy = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("export", "Write a scene's protocol as another code's input");
  // Without the code's name, say which there is (CLI11's own message names none).
  cmd->callback([cmd]() {
    if (!cmd->get_subcommands().empty()) return;
    std::cerr << "interlock export: name the code: interlock export lammps SCENE -o DIR (LAMMPS is the only one)\n";
    setExitCode(2);
  });
  CLI::App* lammps = cmd->add_subcommand(
      "lammps", "A LAMMPS input deck (GRANULAR, RIGID) running the scene's protocol: the fill's placement, the law, "
                "the walls, the taps and the relaxations; runs on one core or with mpirun");
  lammps->add_option("scene", options->scenePath, "Scene file (TOML)")->required();
  lammps->add_option("--taps", options->taps, "Number of taps (overrides [tapping] taps)");
  addSeedOption(lammps, options);
  lammps->add_option("--set", options->overrides, "Override a scene key: section.key=value (TOML value); repeatable");
  auto* from = lammps->add_option("--from", options->from,
                                  "Start from this run file's last rest state (velocities zeroed) instead of the fill, "
                                  "e.g. data/packings/settled-phi0.494-n1000.h5");
  lammps->add_flag("--keep-velocities", options->keepVelocities,
                   "With --from: keep the stored state's velocities and relax it to rest as rest state 0")
      ->needs(from);
  lammps->add_option("--step-study", *stepStudy,
                     "LAMMPS's own step study (validation/lammps_step.py: data/lammps/step.toml): the deck takes its "
                     "step and prints its evidence");
  lammps->add_option("-o,--output", *directory, "Directory to write (created if absent)")->required();
  lammps->callback([options, directory, stepStudy]() {
    options->version = INTERLOCK_VERSION " (" INTERLOCK_GIT_HASH ")";
    setExitCode(commands::exportLammps(*options, *directory, std::cout, std::cerr, *stepStudy));
  });
}

}  // namespace interlock::app
