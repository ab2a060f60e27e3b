// `interlock run`: parse the command line and call the runner.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "runner/runner.hpp"

namespace interlock::app {

void registerRun(CLI::App& app) {
  auto options = std::make_shared<runner::RunOptions>();
  CLI::App* cmd = app.add_subcommand("run", "Run a scene (fill, taps, relaxations) and record it in HDF5");
  cmd->add_option("scene", options->scenePath, "Scene file (TOML), e.g. data/scenes/quick.toml")->required();
  cmd->add_option("--engine", options->engine, "Engine: dem or bullet (overrides [run] engine)");
  cmd->add_option("--taps", options->taps, "Number of taps (overrides [tapping] taps)");
  cmd->add_option("--seed", options->seed, "Random seed of the fill (overrides [run] seed)");
  cmd->add_option("--set", options->overrides, "Override a scene key: section.key=value (TOML value); repeatable");
  cmd->add_option("-o,--output", options->output, "Output HDF5 file (default: <scene name>.h5)");
  cmd->add_flag("--resume", options->resume,
                "Continue the interrupted run recorded in the output file (a missing file: start the run)");
  cmd->add_flag("--force", options->force, "Replace an existing output file (without it, an existing output is refused)");
  cmd->add_flag("!--no-progress", options->progress, "Do not print the progress line");
  cmd->callback([options]() {
    options->version = INTERLOCK_VERSION " (" INTERLOCK_GIT_HASH ")";
    setExitCode(runner::runScene(*options, std::cout, std::cerr));
  });
}

}  // namespace interlock::app
