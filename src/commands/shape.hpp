#pragma once
// `interlock shape`: one grain (of the family, or from a spheres file), as text or JSON (lengths
// in units of D).
#include <iosfwd>
#include <optional>
#include <string>

namespace interlock::commands {

struct ShapeOptions {
  std::string sphericity;  ///< as typed, parsed here so that "abc" gets our message
  std::optional<double> armRatio;
  std::string spheres;     ///< a spheres file (scene/spheres_file.hpp), instead of the family
  double diameter = 0.01;  ///< (unit: m)
  bool json = false;
};

/// Print the grain `options` name. Exit code: 0, or 2 for a bad or missing sphericity or file.
int printShape(const ShapeOptions& options, std::ostream& out, std::ostream& err);

}  // namespace interlock::commands
