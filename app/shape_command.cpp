// `interlock shape`: parse the command line and call the runner's printer.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/shape.hpp"

namespace interlock::app {

void registerShape(CLI::App& app) {
  auto options = std::make_shared<commands::ShapeOptions>();
  CLI::App* cmd = app.add_subcommand("shape", "Print a grain (of a given sphericity, or from a spheres file): "
                                              "volume, area, sphericity, Feret widths, inertia, child centres");
  auto* phi = cmd->add_option("--sphericity,-s", options->sphericity,
                              "Sphericity phi in (phi_min, 1]; phi = 1 is a plain sphere");
  auto* arm = cmd->add_option("--arm-ratio,-a", options->armRatio,
                              "Arm ratio a = d/R in [0, 1.5) instead of a sphericity");
  auto* spheres = cmd->add_option("--spheres", options->spheres,
                                  "A CSV of sphere centres and radii (first line '# units: m' or '# units: diameters'; "
                                  "docs/scenes.md) instead of the family: its union's properties");
  phi->excludes(arm);
  spheres->excludes(phi)->excludes(arm);
  cmd->add_option("--diameter,-D", options->diameter, "Volume-equivalent diameter D (unit: m)")
      ->capture_default_str();
  cmd->add_flag("--json", options->json, "Print one JSON object, lengths in units of D");
  cmd->callback([options]() { setExitCode(commands::printShape(*options, std::cout, std::cerr)); });
}

}  // namespace interlock::app
