// `interlock bench`: parse the command line and call the runner's benchmark.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/bench.hpp"

namespace interlock::app {

void registerBench(CLI::App& app) {
  auto options = std::make_shared<commands::BenchOptions>();
  CLI::App* cmd = app.add_subcommand("bench", "Time per step of each engine on stored packings (data/packings/*.h5)");
  cmd->add_option("packings", options->packings, "Run files whose last snapshot is the packing")->required();
  cmd->add_option("--engines", options->engines, "Engines to time")->capture_default_str();
  cmd->add_option("--threads", options->threads, "Thread counts to time")->capture_default_str();
  cmd->add_option("--steps", options->steps, "Timed steps per configuration")->capture_default_str();
  cmd->add_flag("--json", options->json, "One JSON object per configuration");
  cmd->add_flag("--adaptive", options->adaptive,
                "Also time the adaptive thread choice (integration.adaptive_threads) over the most --threads");
  cmd->add_option("--set", options->overrides,
                  "Override a key of the packing's scene: section.key=value (TOML value), e.g. integration.verlet_skin=1; "
                  "dt follows from the scene as in a run");
  cmd->callback([options]() { setExitCode(commands::bench(*options, std::cout, std::cerr)); });
}

}  // namespace interlock::app
