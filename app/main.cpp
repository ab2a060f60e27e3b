// interlock: command-line entry point. Parses options and calls the library; no physics here.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <iostream>

#include "app_commands.hpp"
#include "runner/exit_codes.hpp"

namespace interlock::app {
namespace {
int gExitCode = 0;  // set by whichever subcommand ran
}  // namespace
int exitCode() { return gExitCode; }
void setExitCode(int code) { gExitCode = code; }
}  // namespace interlock::app

int main(int argc, char** argv) {
  // How OpenMP's idle threads wait between the step's parallel regions. libgomp's default spins
  // for about a millisecond, which fights any other process on the cores (with one competing
  // process the DEM on 2 threads took twice as long as on 1); sleeping at once (the passive
  // policy) costs every quiet step a wake-up (0.33 against 0.26 ms on 2 threads). A short spin
  // (1000 iterations, a few microseconds) is as fast as spinning on a quiet machine, and on a
  // loaded one the engine's adaptive thread choice moves to one thread (docs/performance.md).
  // libgomp reads its settings when it is loaded, before main, so the program restarts itself
  // once with GOMP_SPINCOUNT set, unless the user chose a policy or a spin count.
  if (std::getenv("OMP_WAIT_POLICY") == nullptr && std::getenv("GOMP_SPINCOUNT") == nullptr) {
    setenv("GOMP_SPINCOUNT", "1000", 1);
    execv("/proc/self/exe", argv);  // returns only on failure: then go on with libgomp's default
  }
  CLI::App app{"interlock: random packings of nonconvex grains under tapping "
               "(Ludewig & Vandewalle, PRE 85, 051307, 2012)"};
  app.set_version_flag("--version", std::string(INTERLOCK_VERSION " (" INTERLOCK_GIT_HASH ")"));
  app.require_subcommand(1);
  interlock::app::registerShape(app);
  interlock::app::registerRun(app);
  interlock::app::registerAnalyze(app);
  interlock::app::registerBench(app);
  interlock::app::registerCompare(app);
  interlock::app::registerPlan(app);
  interlock::app::registerMeasure(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version are ParseErrors of code 0; every real one (a typo in an option, a
    // value of the wrong type) is bad input: the documented exit code 2, not CLI11's own.
    return app.exit(e) == 0 ? 0 : interlock::runner::kExitBadInput;
  } catch (const std::exception& e) {
    // Whatever a command did not handle itself: one message and its documented code, never an abort.
    const auto used = app.get_subcommands();
    std::cerr << "interlock" << (used.empty() ? "" : " " + used.front()->get_name()) << ": " << e.what() << "\n";
    return interlock::runner::exitCodeFor(e);
  }
  return interlock::app::exitCode();
}
