#pragma once
// The commands' JSON output: a number as JSON (null for NaN and infinities).
#include <cmath>
#include <cstdio>
#include <string>

namespace interlock::runner {

inline std::string jsonNumber(double v, int digits = 8) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

}  // namespace interlock::runner
