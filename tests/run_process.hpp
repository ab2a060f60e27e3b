#pragma once
// `interlock run` in a child process, for the tests that kill, interrupt or race real runs.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <string>
#include <vector>

namespace interlock::testing {

/// `BINARY run ARGS` in a child process, stdout discarded, stderr to `errPath`.
inline pid_t spawnRun(const std::string& binary, std::vector<std::string> args, const std::string& errPath = "/dev/null") {
  const pid_t pid = fork();
  if (pid == 0) {
    args.insert(args.begin(), {binary, "run"});
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (!freopen("/dev/null", "w", stdout) || !freopen(errPath.c_str(), "w", stderr)) _exit(127);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

/// The child's exit code, or 128 + the signal that killed it (as a shell reports it).
inline int waitFor(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace interlock::testing
