// `interlock plan`: parse the command line and print the resolved plan of a scene.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/plan.hpp"

namespace interlock::app {

void registerPlan(CLI::App& app) {
  auto options = std::make_shared<commands::RunOptions>();
  auto json = std::make_shared<bool>(false);
  auto placement = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("plan", "Print what a run of the scene would do (dt, contact times, laws, "
                                             "protocol, effects) without running it");
  cmd->add_option("scene", options->scenePath, "Scene file (TOML)")->required();
  cmd->add_option("--engine", options->engine, "Engine: dem or bullet (overrides [run] engine)");
  cmd->add_option("--taps", options->taps, "Number of taps (overrides [tapping] taps)");
  addSeedOption(cmd, options);
  cmd->add_option("--set", options->overrides, "Override a scene key: section.key=value (TOML value); repeatable");
  cmd->add_flag("--json", *json, "Print one JSON object (keys include dt, contact_time, effects)");
  cmd->add_flag("--placement", *placement,
                "With --json: also the grain's child spheres and inertia, the container and the fill's initial "
                "placement (to start the same run in another code)")
      ->needs("--json");
  cmd->callback([options, json, placement]() {
    setExitCode(commands::printPlan(*options, *json, *placement, std::cout, std::cerr));
  });
}

}  // namespace interlock::app
