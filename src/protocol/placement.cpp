#include "protocol/placement.hpp"

#include <chrono>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <unordered_map>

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
  // The grains placed so far, by cells one diameter wide: a candidate can only meet a grain in
  // its own or a neighbouring cell, so it is tested against those alone (the test and the order
  // of the draws are those of the test against every grain: the same placement, bit for bit, in
  // time linear in the number of grains instead of quadratic).
  const auto cellOf = [&](double x) { return static_cast<std::int64_t>(std::floor(x / diameter)); };
  const auto key = [](std::int64_t i, std::int64_t j, std::int64_t k) {
    return ((i + (1 << 20)) << 42) | ((j + (1 << 20)) << 21) | (k + (1 << 20));
  };
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> cells;
  const auto start = std::chrono::steady_clock::now();
  auto lastReport = start;
  double layerBottom = s.baseHeight;
  constexpr int kMissesPerLayer = 2000;
  while (grains.size() < s.grains) {
    int misses = 0;
    while (misses < kMissesPerLayer && grains.size() < s.grains) {
      const double r = s.columnRadius * std::sqrt(uniform());
      const double phi = 2.0 * M_PI * uniform();
      const engine::Vec3 p(r * std::cos(phi), r * std::sin(phi), layerBottom + diameter * uniform());
      const std::int64_t ci = cellOf(p.x()), cj = cellOf(p.y()), ck = cellOf(p.z());
      bool free = true;
      for (std::int64_t di = -1; di <= 1 && free; ++di) {
        for (std::int64_t dj = -1; dj <= 1 && free; ++dj) {
          for (std::int64_t dk = -1; dk <= 1 && free; ++dk) {
            const auto cell = cells.find(key(ci + di, cj + dj, ck + dk));
            if (cell == cells.end()) continue;
            for (std::uint32_t j : cell->second) {
              if (!((grains[j].position - p).squaredNorm() >= diameter * diameter)) {
                free = false;
                break;
              }
            }
          }
        }
      }
      if (!free) {
        ++misses;
        continue;
      }
      cells[key(ci, cj, ck)].push_back(static_cast<std::uint32_t>(grains.size()));
      if (s.progress && std::chrono::steady_clock::now() - lastReport > std::chrono::seconds(2)) {
        lastReport = std::chrono::steady_clock::now();
        s.progress(grains.size(), std::chrono::duration<double>(lastReport - start).count());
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
