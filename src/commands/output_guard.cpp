#include "commands/output_guard.hpp"

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <ostream>
#include <sys/file.h>
#include <unistd.h>

#include "io/run_file.hpp"

namespace interlock::commands {
namespace {

// SIGINT and SIGTERM: the run file on disk is always a complete set of rest states (it is
// replaced atomically after each), so the handler only says where the run stopped and how to go
// on, with async-signal-safe calls, and exits with 128 + the signal.
volatile std::sig_atomic_t gInterruptedTap = -1;  // the tap in progress (0: the fill), or -1
volatile std::sig_atomic_t gFillCheckpointed = 0;  // the file holds a checkpoint of the fill
char gResumeHint[512] = "";
char gLockPath[4096] = "";  // the output's lock file, removed by the handler before it exits

void onInterrupt(int signal) {
  if (gLockPath[0]) ::unlink(gLockPath);  // async-signal-safe; the kernel drops the flock at exit
  char message[640];
  std::size_t length = 0;
  auto put = [&](const char* text) {
    while (*text && length + 1 < sizeof message) message[length++] = *text++;
  };
  put("\ninterlock run: interrupted ");
  const long tap = gInterruptedTap;
  if (tap == 0 && gFillCheckpointed) {
    put("during the fill; the file holds its last checkpoint");
  } else if (tap <= 0) {
    put(tap == 0 ? "during the fill, before its first checkpoint: nothing to resume, start it again\n"
                 : "before the first step (while the grains were placed): nothing to resume, start it again\n");
    if (write(STDERR_FILENO, message, length) < 0) {
    }
    _exit(128 + signal);
  } else {
    char digits[24];
    int n = 0;
    for (long t = tap; t > 0 && n < 23; t /= 10) digits[n++] = static_cast<char>('0' + t % 10);
    put("at tap ");
    while (n > 0 && length + 1 < sizeof message) message[length++] = digits[--n];
  }
  if (tap > 0) put("; the file holds every completed rest state");
  put("; resume with --resume");
  put(gResumeHint);
  put("\n");
  if (write(STDERR_FILENO, message, length) < 0) {
  }
  _exit(128 + signal);
}

}  // namespace

void installInterruptHandler() {
  std::signal(SIGINT, onInterrupt);
  std::signal(SIGTERM, onInterrupt);
}
void interruptRemovesLock(const std::string& outputPath) {
  std::snprintf(gLockPath, sizeof gLockPath, "%s.lock", outputPath.c_str());
}
void interruptNamesOutput(const std::string& outputPath) {
  std::snprintf(gResumeHint, sizeof gResumeHint, " (-o %s)", outputPath.c_str());
}
void interruptAtTap(long tap) { gInterruptedTap = static_cast<std::sig_atomic_t>(tap); }
void interruptFillCheckpointed(bool checkpointed) { gFillCheckpointed = checkpointed ? 1 : 0; }

OutputLock::OutputLock(std::string path) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    openError_ = errno;
    return;
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    char buf[32] = {};
    if (::read(fd_, buf, sizeof buf - 1) > 0) holder_ = "pid " + std::string(buf);
    ::close(fd_);
    fd_ = -1;
    return;
  }
  const std::string pid = std::to_string(::getpid());
  if (::ftruncate(fd_, 0) != 0 || ::write(fd_, pid.data(), pid.size()) < 0) {
  }
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  gLockPath[0] = '\0';  // no later interrupt removes a lock file another run may have made
  ::unlink(path_.c_str());
  ::close(fd_);
}

OutputCheck checkOutput(const RunOptions& options, const std::string& outputPath, bool recordedScene, std::ostream& out,
                        std::ostream& err) {
  namespace fs = std::filesystem;
  const fs::path parent = fs::path(outputPath).parent_path().empty() ? fs::path(".") : fs::path(outputPath).parent_path();
  std::error_code ec;
  if (!fs::is_directory(parent, ec)) {
    err << "interlock run: cannot write " << outputPath << ": the directory " << parent.string() << " does not exist\n";
    return OutputCheck::kIo;
  }
  if (access(parent.c_str(), W_OK) != 0) {
    err << "interlock run: cannot write " << outputPath << ": the directory " << parent.string() << " is not writable\n";
    return OutputCheck::kIo;
  }
  // What is at the path: only a regular file is ever written over (atomically, by a rename onto
  // it), and with --force only one that is a run file or empty; a link is refused, not replaced.
  const fs::file_status link = fs::symlink_status(outputPath, ec);
  if (fs::is_symlink(link)) {
    err << "interlock run: " << outputPath << " is a symbolic link (to " << fs::read_symlink(outputPath, ec).string()
        << "); give the file itself as the output, a run never replaces a link\n";
    return OutputCheck::kBadInput;
  }
  const bool exists = fs::exists(link);
  if (exists && !fs::is_regular_file(link)) {
    err << "interlock run: " << outputPath << " is " << (fs::is_directory(link) ? "a directory" : "not a regular file")
        << "; a run writes only a regular file\n";
    return OutputCheck::kBadInput;
  }
  // The output must not be one of the inputs: the scene, or the packing a run starts from.
  for (const std::string& input : {options.scenePath, options.from}) {
    if (!exists || input.empty() || !fs::exists(input, ec)) continue;
    if (fs::equivalent(input, outputPath, ec)) {
      err << "interlock run: the output " << outputPath << " is the run's input " << input
          << "; choose another output\n";
      return OutputCheck::kBadInput;
    }
  }
  if (exists && options.force && !options.resume && fs::file_size(outputPath, ec) > 0 && !io::isRunFile(outputPath)) {
    err << "interlock run: " << outputPath << " is not an interlock run file; --force replaces only a run file"
        << " (or an empty file)\n";
    return OutputCheck::kBadInput;
  }
  if (options.resume && !exists && recordedScene) {
    err << "interlock run: " << outputPath << " does not exist, and without a scene file there is nothing to start\n";
    return OutputCheck::kBadInput;
  }
  if (options.resume && !exists) {
    out << "interlock run: " << outputPath << " does not exist: starting the run\n";
    return OutputCheck::kFresh;
  }
  if (!options.resume && exists && !options.force) {
    err << "interlock run: " << outputPath << " exists: --resume continues it, --force replaces it\n";
    return OutputCheck::kBadInput;
  }
  return OutputCheck::kOk;
}

}  // namespace interlock::commands
