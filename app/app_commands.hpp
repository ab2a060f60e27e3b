#pragma once
// Each subcommand registers its options and a callback; the callback sets the exit code.
#include <CLI/CLI.hpp>
#include <memory>

#include "commands/run.hpp"

namespace interlock::app {

/// Exit code of the subcommand that ran (0 unless it reported an error).
int exitCode();
void setExitCode(int code);

void registerShape(CLI::App& app);
void registerRun(CLI::App& app);
void registerAnalyze(CLI::App& app);
void registerBench(CLI::App& app);
void registerCompare(CLI::App& app);
void registerPlan(CLI::App& app);
void registerMeasure(CLI::App& app);
void registerExport(CLI::App& app);

/// `--seed` (shared by run and plan): a whole number 0 .. 2^63 - 1 into options->seed.
void addSeedOption(CLI::App* cmd, const std::shared_ptr<commands::RunOptions>& options);

}  // namespace interlock::app
