#pragma once
// Initial placement of the fill protocol: grains at random, non-overlapping positions and
// random orientations in a column above the floor of the container.

#include <cstdint>
#include <functional>
#include <vector>

#include "engine/engine.hpp"

namespace interlock::protocol {

struct PlacementSettings {
  std::size_t grains = 1000;
  /// Column radius available to grain centres (unit: m): container radius minus the
  /// bounding radius, so that no child starts inside the wall.
  double columnRadius = 0.045;
  /// Height of the lowest grain centre above the floor (unit: m).
  double baseHeight = 0.01;
  /// Centre-to-centre clearance between bounding spheres, in units of the bounding diameter
  /// (dimensionless): the column is filled by rejection on bounding spheres.
  double clearance = 0.05;
  std::uint64_t seed = 1;
  /// Called every two seconds or so of a long placement with the grains placed and the seconds
  /// spent (a progress line); empty: nothing is reported.
  std::function<void(std::size_t placed, double seconds)> progress;
};

/// Random non-overlapping grains (bounding spheres apart), uniformly random orientations,
/// at rest. The column grows upwards as needed. Deterministic in the seed.
std::vector<engine::GrainState> randomColumn(const geometry::GrainShape& shape, const PlacementSettings& settings);

}  // namespace interlock::protocol
