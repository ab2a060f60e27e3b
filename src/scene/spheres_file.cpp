#include "scene/spheres_file.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "scene/scene.hpp"

namespace interlock::scene {
namespace {

std::string trimmed(const std::string& s) {
  const auto begin = s.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return "";
  return s.substr(begin, s.find_last_not_of(" \t\r") - begin + 1);
}

}  // namespace

const std::vector<std::string>& sphereUnits() {
  static const std::vector<std::string> units = {"m", "diameters"};
  return units;
}

SpheresFile readSpheresFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw SceneError(path + ": cannot open the spheres file");
  SpheresFile out;
  std::string line;
  long number = 0;
  const std::string unitsLine = "'# units: m' or '# units: diameters'";
  while (std::getline(in, line)) {
    ++number;
    const std::string text = trimmed(line);
    const std::string where = path + ":" + std::to_string(number) + ": ";
    if (number == 1) {
      const std::string prefix = "# units:";
      if (text.rfind(prefix, 0) != 0) throw SceneError(where + "the first line must state the units: " + unitsLine);
      out.unit = trimmed(text.substr(prefix.size()));
      bool known = false;
      for (const std::string& u : sphereUnits()) known = known || out.unit == u;
      if (!known) throw SceneError(where + "unknown unit '" + out.unit + "': " + unitsLine);
      continue;
    }
    if (text.empty() || text[0] == '#') continue;
    std::vector<std::string> fields;
    std::stringstream split(text);
    for (std::string field; std::getline(split, field, ',');) fields.push_back(trimmed(field));
    if (out.spheres.empty() && fields.size() == 4 && fields[0] == "x") continue;  // the column names
    if (fields.size() != 4)
      throw SceneError(where + "expected 4 values (x, y, z, radius), got " + std::to_string(fields.size()));
    std::array<double, 4> sphere{};
    for (std::size_t k = 0; k < 4; ++k) {
      std::size_t used = 0;
      double value = 0.0;
      try {
        value = std::stod(fields[k], &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != fields[k].size() || fields[k].empty() || !std::isfinite(value))
        throw SceneError(where + "column " + std::to_string(k + 1) + ": '" + fields[k] + "' is not a finite number");
      sphere[k] = value;
    }
    if (!(sphere[3] > 0.0)) throw SceneError(where + "the radius must be positive (unit: " + out.unit + ")");
    out.spheres.push_back(sphere);
  }
  if (number == 0) throw SceneError(path + ":1: the file is empty; the first line must state the units: " + unitsLine);
  if (out.spheres.empty()) throw SceneError(path + ": no spheres (one line of x, y, z, radius per sphere)");
  return out;
}

}  // namespace interlock::scene
