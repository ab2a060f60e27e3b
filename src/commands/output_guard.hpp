#pragma once
// What guards a run's output while the run writes it (docs/output.md): the checks before anything
// is written, one writer at a time (a lock beside the file), and what an interrupt says.

#include <iosfwd>
#include <string>

#include "commands/run.hpp"

namespace interlock::commands {

enum class OutputCheck { kOk, kFresh, kBadInput, kIo };

/// The output's directory must exist and be writable (else kIo); an existing file is never
/// replaced silently (kBadInput); a resume of a file that does not exist starts it (kFresh) if
/// there is a scene to start from. Messages go to `out` and `err`.
OutputCheck checkOutput(const RunOptions& options, const std::string& outputPath, bool recordedScene, std::ostream& out,
                        std::ostream& err);

/// flock on OUTPUT.lock for the run's duration (released by the kernel if the process dies; the
/// file is removed when the run ends normally). The holder's pid is written into it.
class OutputLock {
 public:
  explicit OutputLock(std::string path);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  bool held() const { return fd_ >= 0; }
  /// The lock file could not be created at all (errno), as opposed to being held by another run.
  int openError() const { return openError_; }
  std::string holder() const { return holder_.empty() ? "lock " + path_ + " held" : holder_ + ", lock " + path_; }

 private:
  std::string path_;
  std::string holder_;
  int fd_ = -1;
  int openError_ = 0;
};

/// SIGINT and SIGTERM from now on: the handler says where the run stopped and how to go on, and
/// exits with 128 + the signal (the run file on disk is always a complete set of rest states).
void installInterruptHandler();
/// What the handler says: the lock file it removes, the output it names in the resume hint, the
/// tap in progress (0: the fill), and whether the file holds a checkpoint of the fill.
void interruptRemovesLock(const std::string& outputPath);
void interruptNamesOutput(const std::string& outputPath);
void interruptAtTap(long tap);
void interruptFillCheckpointed(bool checkpointed);

}  // namespace interlock::commands
