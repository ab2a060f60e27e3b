#pragma once
// A grain's spheres from a CSV file ([grain] spheres = "FILE", `interlock shape --spheres FILE`):
//
//   # units: m                  (or: # units: diameters)
//   x, y, z, radius             (optional column names)
//   0.0, 0.0, -0.002, 0.004
//   0.0, 0.0,  0.002, 0.004
//
// One sphere per line: centre x, y, z and radius, separated by commas; blank lines and further
// lines starting with '#' are skipped. The first line states the unit of every length: "m" (the
// grain is these spheres) or "diameters" (the grain is these spheres scaled so that its
// volume-equivalent diameter is the scene's [grain] diameter).

#include <array>
#include <string>
#include <vector>

namespace interlock::scene {

struct SpheresFile {
  std::string unit;                           ///< "m" or "diameters"
  std::vector<std::array<double, 4>> spheres;  ///< x, y, z, radius (unit: `unit`)
};

/// The units a spheres file may state.
const std::vector<std::string>& sphereUnits();

/// Read and check a spheres file. Throws SceneError "FILE:LINE: what is wrong".
SpheresFile readSpheresFile(const std::string& path);

}  // namespace interlock::scene
