// interlock: command-line entry point. Parses options and calls the library; no physics here.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <unistd.h>
#include <iostream>

#include "app_commands.hpp"
#include "commands/exit_codes.hpp"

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
  interlock::app::registerExport(app);
  const auto command = [&app] {
    const auto used = app.get_subcommands();
    return std::string("interlock") + (used.empty() ? "" : " " + used.front()->get_name());
  };
  // The first word names the command: `help [COMMAND]` prints the help, an unknown word is named
  // (CLI11 alone says "A subcommand is required" or "argument was not expected").
  if (argc >= 2 && argv[1][0] != '-') {
    const std::string word = argv[1];
    std::vector<std::string> commands;
    for (const CLI::App* sub : app.get_subcommands({})) commands.push_back(sub->get_name());
    if (word == "help") {
      const CLI::App* sub = nullptr;
      if (argc >= 3)
        for (const CLI::App* s : app.get_subcommands({}))
          if (s->get_name() == argv[2]) sub = s;
      std::cout << (sub ? sub->help() : app.help());
      return argc >= 3 && !sub ? interlock::commands::kExitBadInput : 0;
    }
    if (std::find(commands.begin(), commands.end(), word) == commands.end()) {
      std::string known;
      for (const std::string& c : commands) known += (known.empty() ? "" : ", ") + c;
      std::cerr << "interlock: unknown command '" << word << "' (commands: " << known << "; interlock --help)\n";
      return interlock::commands::kExitBadInput;
    }
  }
  int code = 0;
  try {
    app.parse(argc, argv);
    code = interlock::app::exitCode();
  } catch (const CLI::ParseError& e) {
    // --help and --version are ParseErrors of code 0; every real one (a typo in an option, a
    // value of the wrong type) is bad input: the documented exit code 2, not CLI11's own.
    code = app.exit(e) == 0 ? 0 : interlock::commands::kExitBadInput;
  } catch (const std::exception& e) {
    // Whatever a command did not handle itself: one message and its documented code, never an abort.
    std::cerr << command() << ": " << e.what() << "\n";
    code = interlock::commands::exitCodeFor(e);
  }
  // Standard output is what some commands make (a CSV, JSON, a plan): a write to it that failed
  // (a full disk, /dev/full) is an I/O error, never a silent success with a cut file. A reader
  // that went away (`| head`) is not an error of ours: as with SIGPIPE, no message.
  errno = 0;
  std::cout.flush();
  const bool failed = std::fflush(stdout) != 0 || std::ferror(stdout) || !std::cout;
  if (failed) {
    if (errno == EPIPE) return 128 + SIGPIPE;
    std::cerr << command() << ": cannot write to standard output" << (errno ? std::string(" (") + std::strerror(errno) + ")" : "")
              << "; what it printed is incomplete\n";
    return interlock::commands::kExitIo;
  }
  return code;
}
