// `interlock analyze`: parse the command line and call the runner's summary.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "runner/analyze.hpp"

namespace interlock::app {

void registerAnalyze(CLI::App& app) {
  struct Options {
    std::string file;
    bool json = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("analyze", "Summarise a run file: eta0, eta, Z, C, mu_r, lambda, C/lambda and "
                                                "the eq. (4) fit; works on a run in progress");
  cmd->add_option("file", options->file, "Run file (HDF5) written by interlock run")->required();
  cmd->add_flag("--json", options->json, "Print one JSON object");
  cmd->callback([options]() { setExitCode(runner::analyzeFile(options->file, options->json, std::cout, std::cerr)); });
}

}  // namespace interlock::app
