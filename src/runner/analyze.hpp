#pragma once
// `interlock analyze FILE`: the summary of a run file, also while the run is in progress or
// after it was interrupted (the file is always a complete rest state, docs/output.md).
#include <iosfwd>
#include <string>

namespace interlock::runner {

/// Exit codes: 0, or 4 if the file cannot be read.
int analyzeFile(const std::string& path, bool json, std::ostream& out, std::ostream& err);

}  // namespace interlock::runner
