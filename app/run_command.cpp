// `interlock run`: parse the command line and call the runner.
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "app_commands.hpp"
#include "commands/run.hpp"

namespace interlock::app {

// The seed: a whole number 0 .. 2^63 - 1 (the range of a TOML integer, so that the recorded
// scene can hold it), digits only: "-1", "1.5" and "1e23" are bad input, not some other seed.
void addSeedOption(CLI::App* cmd, const std::shared_ptr<commands::RunOptions>& options) {
  cmd->add_option_function<std::string>(
         "--seed",
         [options](const std::string& text) { options->seed = std::stoull(text); },
         "Random seed of the fill, 0 .. 2^63-1 (overrides [run] seed)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            const bool digits = !text.empty() && text.size() <= 19 &&
                                text.find_first_not_of("0123456789") == std::string::npos;
            if (!digits || std::stoull(text) > 9223372036854775807ULL)
              return "the seed must be a whole number from 0 to 2^63-1, got '" + text + "'";
            return "";
          },
          "SEED"));
}

void registerRun(CLI::App& app) {
  auto options = std::make_shared<commands::RunOptions>();
  CLI::App* cmd = app.add_subcommand("run", "Run a scene (fill, taps, relaxations) and record it in HDF5");
  cmd->add_option("scene", options->scenePath,
                  "Scene file (TOML), e.g. data/scenes/quick.toml; with --resume it may be left out (the run's "
                  "recorded scene is used)");
  cmd->add_option("--engine", options->engine, "Engine: bullet (the default) or dem, the validation reference (overrides [run] engine)");
  cmd->add_option("--taps", options->taps, "Number of taps (overrides [tapping] taps)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            const bool digits = !text.empty() && text.size() <= 9 && text.find_first_not_of("0123456789") == std::string::npos;
            return digits ? "" : "--taps expects a whole number of taps, 0 or more, got '" + text + "'";
          },
          "TAPS"));
  addSeedOption(cmd, options);
  cmd->add_option("--set", options->overrides, "Override a scene key: section.key=value (TOML value); repeatable");
  cmd->add_option("-o,--output", options->output, "Output HDF5 file (default: <scene name>.h5)");
  auto* from = cmd->add_option("--from", options->from,
                               "Start from this run file's last rest state (velocities zeroed) instead of the fill, "
                               "e.g. data/packings/settled-phi0.798-n1000.h5");
  auto* resume = cmd->add_flag("--resume", options->resume,
                "Continue the interrupted run recorded in the output file (a missing file: start the run)");
  from->excludes(resume);
  cmd->add_flag("--keep-velocities", options->keepVelocities,
                "With --from: keep the stored state's velocities (a pile in motion, e.g. a run whose last relaxation "
                "was cut at max_time) and relax it to rest as rest state 0")
      ->needs(from);
  cmd->add_flag("--force", options->force, "Replace an existing output file (without it, an existing output is refused)");
  cmd->add_flag("!--no-progress", options->progress, "Do not print the progress line");
  cmd->add_option("--fill-checkpoint", options->fillCheckpointSeconds,
                  "Wall seconds between checkpoints during the fill (default 10)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            char* end = nullptr;
            const double seconds = std::strtod(text.c_str(), &end);
            const bool ok = end && *end == '\0' && end != text.c_str() && std::isfinite(seconds) && seconds > 0.0;
            return ok ? "" : "--fill-checkpoint expects a positive number of seconds, got '" + text + "'";
          },
          "SECONDS"));
  cmd->callback([options, cmd]() {
    options->outputGiven = cmd->count("--output") > 0;
    options->version = INTERLOCK_VERSION " (" INTERLOCK_GIT_HASH ")";
    setExitCode(commands::runScene(*options, std::cout, std::cerr));
  });
}

}  // namespace interlock::app
