// `interlock analyze`: parse the command line and call the runner's summary.
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/analyze.hpp"

namespace interlock::app {

void registerAnalyze(CLI::App& app) {
  auto options = std::make_shared<commands::AnalyzeOptions>();
  CLI::App* cmd = app.add_subcommand("analyze", "Summarise a run file: eta0, eta, Z, C, mu_r, lambda, C/lambda and "
                                                "the eq. (4) fit; works on a run in progress");
  cmd->add_option("file", options->file, "Run file (HDF5) written by interlock run")->required();
  cmd->add_flag("--json", options->json, "Print one JSON object (the summary, with units)");
  auto* perTap = cmd->add_flag("--per-tap", options->perTap,
                               "One row per rest state: tap, time, eta, eta_bulk, Z, C, mu_r, lambda, C_over_lambda, "
                               "relax_reached_rest");
  cmd->add_flag("--csv", options->csv, "With --per-tap: comma-separated values, a header line first")->needs(perTap);
  cmd->add_option("--up-to", options->upTo,
                  "The run as it stood after tap T: values at T, mu_r over the 50 taps up to T, the eq. (4) fit over "
                  "taps 0..T (with --per-tap: rows 0..T)")
      ->check([](const std::string& v) {
        return v.empty() || v[0] == '-' ? std::string("a tap number, 0 or more, not " + v) : std::string();
      });
  perTap->excludes(cmd->get_option("--json"));
  cmd->callback([options]() { setExitCode(commands::analyzeFile(*options, std::cout, std::cerr)); });
}

}  // namespace interlock::app
