// `interlock measure`: parse the command line and apply interlock's observables to a peer's run file.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/measure.hpp"

namespace interlock::app {

void registerMeasure(CLI::App& app) {
  auto options = std::make_shared<commands::MeasureOptions>();
  CLI::App* cmd = app.add_subcommand(
      "measure", "Add interlock's eta, eta_bulk, mu_r and lambda to a run file another code wrote in interlock's "
                 "layout (validation/peers/yade_run.py); Z, C and the forces stay the file's own");
  cmd->add_option("file", options->file, "Run file (HDF5) with a snapshot at every rest state to measure")->required();
  cmd->callback([options]() { setExitCode(commands::measureRun(*options, std::cout, std::cerr)); });
}

}  // namespace interlock::app
