#include "protocol/placement.hpp"

#include <cmath>
#include <random>
#include <stdexcept>

namespace interlock::protocol {

std::vector<engine::GrainState> randomColumn(const geometry::GrainShape& shape, const PlacementSettings& s) {
  const double diameter = 2.0 * shape.boundingRadius * (1.0 + s.clearance);
  if (!(s.columnRadius > 0.0)) {
    throw std::invalid_argument("fill: the container is narrower than one grain");
  }
  // Rejection sampling, layer by layer: each layer is one bounding diameter thick, and a
  // layer is closed after a fixed number of consecutive misses. std::mt19937_64 with explicit
  // uniform transforms keeps the sequence identical across platforms and library versions.
  std::mt19937_64 rng(s.seed);
  auto uniform = [&rng]() { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<engine::GrainState> grains;
  grains.reserve(s.grains);
  double layerBottom = s.baseHeight;
  constexpr int kMissesPerLayer = 2000;
  while (grains.size() < s.grains) {
    int misses = 0;
    while (misses < kMissesPerLayer && grains.size() < s.grains) {
      const double r = s.columnRadius * std::sqrt(uniform());
      const double phi = 2.0 * M_PI * uniform();
      const engine::Vec3 p(r * std::cos(phi), r * std::sin(phi), layerBottom + diameter * uniform());
      bool free = true;
      for (std::size_t j = 0; j < grains.size() && free; ++j) {
        free = (grains[j].position - p).squaredNorm() >= diameter * diameter;
      }
      if (!free) {
        ++misses;
        continue;
      }
      misses = 0;
      // Uniform random rotation (Shoemake 1992).
      const double u1 = uniform(), u2 = uniform(), u3 = uniform();
      const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
      const double twoPi = 2.0 * M_PI;
      engine::GrainState g;
      g.position = p;
      g.orientation = engine::Quat(b * std::cos(twoPi * u3), a * std::sin(twoPi * u2), a * std::cos(twoPi * u2),
                                   b * std::sin(twoPi * u3));
      grains.push_back(g);
    }
    layerBottom += diameter;
  }
  return grains;
}

}  // namespace interlock::protocol
