#pragma once
// `interlock analyze FILE`: the summary of a run file, also while the run is in progress or
// after it was interrupted (the file is always a complete rest state, docs/output.md); with
// --per-tap, one row per rest state; with --up-to T, the run as it stood after tap T.

#include <iosfwd>
#include <string>

namespace interlock::commands {

struct AnalyzeOptions {
  std::string file;
  bool json = false;    ///< one JSON object (summary) instead of text
  bool perTap = false;  ///< one row per rest state instead of the summary
  bool csv = false;     ///< with perTap: comma-separated, a header line first
  long upTo = -1;       ///< >= 0: only the rest states 0..upTo (values at upTo, μr and the fit over them)
};

/// Exit codes: 0; 2 if upTo is beyond the file's last tap; 4 if the file cannot be read
/// (commands/exit_codes.hpp).
int analyzeFile(const AnalyzeOptions& options, std::ostream& out, std::ostream& err);

}  // namespace interlock::commands
