// `interlock compare`: parse the command line and call the runner's side-by-side comparison.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/compare.hpp"

namespace interlock::app {

void registerCompare(CLI::App& app) {
  auto options = std::make_shared<commands::CompareOptions>();
  CLI::App* cmd = app.add_subcommand("compare", "Run both engines on the same scene and seeds and compare them");
  cmd->add_option("scene", options->scenePath, "Scene file (TOML)")->required();
  cmd->add_option("--seeds", options->seeds, "Seeds per engine (tapping scenes)")->capture_default_str();
  cmd->add_option("--set", options->overrides, "Override a scene key: section.key=value; repeatable");
  cmd->add_option("--threshold", options->threshold, "Fail beyond this many combined standard errors")->capture_default_str();
  cmd->add_option("--collision-tolerance", options->collisionTolerance,
                  "Single-collision scenes: relative tolerance on the final velocities")->capture_default_str();
  cmd->add_option("--output-dir", options->outputDir, "Where the run files go")->capture_default_str();
  cmd->add_flag("--reuse", options->reuse,
                "Use complete run files already in the output directory made from the same scene, overrides and seed");
  cmd->add_flag("--json", options->json, "One JSON object (rows with mean, se, n per engine; the verdict) on stdout");
  cmd->callback([options]() { setExitCode(commands::compare(*options, std::cout, std::cerr)); });
}

}  // namespace interlock::app
