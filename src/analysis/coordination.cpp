#include "analysis/coordination.hpp"

#include <algorithm>
#include <utility>

#include "contact/collision.hpp"

namespace interlock::analysis {

Coordination coordination(std::size_t grainCount, const std::vector<engine::ContactRecord>& contacts) {
  Coordination c;
  if (grainCount == 0) return c;
  std::vector<std::pair<int, int>> pairs;
  std::vector<int> perGrain(grainCount, 0);
  long wall = 0;
  for (const engine::ContactRecord& r : contacts) {
    if (r.grainB < 0) {
      ++wall;
      continue;
    }
    ++c.contactCount;
    pairs.emplace_back(std::min(r.grainA, r.grainB), std::max(r.grainA, r.grainB));
    ++perGrain[static_cast<std::size_t>(r.grainA)];
    ++perGrain[static_cast<std::size_t>(r.grainB)];
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  c.neighbourPairs = static_cast<long>(pairs.size());
  c.neighbours.assign(grainCount, 0);
  for (const auto& [a, b] : pairs) {
    ++c.neighbours[static_cast<std::size_t>(a)];
    ++c.neighbours[static_cast<std::size_t>(b)];
  }
  const double n = static_cast<double>(grainCount);
  c.meanC = 2.0 * static_cast<double>(c.contactCount) / n;
  c.meanZ = 2.0 * static_cast<double>(c.neighbourPairs) / n;
  c.rattlerFraction = static_cast<double>(std::count(perGrain.begin(), perGrain.end(), 0)) / n;
  c.meanWallContacts = static_cast<double>(wall) / n;
  c.contacts = std::move(perGrain);
  return c;
}

ChildView childView(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains) {
  ChildView v;
  v.positions.reserve(grains.size() * shape.childCenters.size());
  for (auto& a : v.axes) a.reserve(grains.size());
  for (const engine::GrainState& g : grains) {
    const Eigen::Matrix3d r = g.orientation.normalized().toRotationMatrix();
    for (const engine::Vec3& c : shape.childCenters) v.positions.push_back(g.position + r * c);
    for (int axis = 0; axis < 3; ++axis) v.axes[static_cast<std::size_t>(axis)].push_back(r.col(axis));
  }
  return v;
}

std::vector<engine::ContactRecord> bruteForceContacts(const geometry::GrainShape& shape,
                                                      const std::vector<engine::GrainState>& grains) {
  const std::vector<engine::Vec3> children = childView(shape, grains).positions;
  const std::size_t k = shape.childCenters.size();
  auto world = [&](std::size_t grain, std::size_t child) -> const engine::Vec3& { return children[grain * k + child]; };
  std::vector<engine::ContactRecord> out;
  for (std::size_t i = 0; i < grains.size(); ++i) {
    for (std::size_t j = i + 1; j < grains.size(); ++j) {
      for (std::size_t a = 0; a < k; ++a) {
        for (std::size_t b = 0; b < k; ++b) {
          contact::Touch touch;
          if (contact::sphereSphere(world(i, a), shape.childRadii[a], world(j, b), shape.childRadii[b], 0.0, touch)) {
            engine::ContactRecord rec;
            rec.grainA = static_cast<int>(i);
            rec.grainB = static_cast<int>(j);
            rec.childA = static_cast<int>(a);
            rec.childB = static_cast<int>(b);
            rec.overlap = touch.overlap;
            rec.normal = touch.normal;
            rec.point = touch.point;
            out.push_back(rec);
          }
        }
      }
    }
  }
  return out;
}

std::vector<engine::ContactRecord> contactsOf(engine::Engine& engine) {
  engine.refreshContacts();
  std::vector<engine::ContactRecord> out;
  engine.forEachContact([&](const engine::ContactRecord& c) { out.push_back(c); });
  return out;
}

}  // namespace interlock::analysis
