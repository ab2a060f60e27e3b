#include "engine/bullet/clump_algorithms.hpp"

#include <algorithm>
#include <cmath>

#include "engine/bullet/container_shape.hpp"

namespace interlock::engine::bullet {
namespace {


// One contact point, written straight into the manifold: the world-space fields the engine
// reads (distance, normal on B, positions, child or wall indices). Bypassing
// btManifoldResult::addContactPoint skips its material callbacks, friction-plane set-up and
// cache search, which matter only to Bullet's own solver; the manifold is rebuilt from scratch
// every step, so the local-space points (used only by refreshContactPoints) are not needed.
void writePoint(btPersistentManifold* manifold, const btVector3& normalOnB, const btVector3& pointOnB, double distance,
                int indexA, int indexB) {
  manifold->clearManifold();
  btManifoldPoint point(btVector3(0, 0, 0), btVector3(0, 0, 0), normalOnB, distance);
  point.m_positionWorldOnB = pointOnB;
  point.m_positionWorldOnA = pointOnB + normalOnB * distance;
  point.m_index0 = indexA;
  point.m_index1 = indexB;
  point.m_partId0 = point.m_partId1 = -1;
  manifold->addManifoldPoint(point, true);
}

}  // namespace

SphereClumpPairAlgorithm::~SphereClumpPairAlgorithm() {
  for (const ChildManifold& m : manifolds_) m_dispatcher->releaseManifold(m.manifold);
}

void SphereClumpPairAlgorithm::processCollision(const btCollisionObjectWrapper* body0,
                                                const btCollisionObjectWrapper* body1, const btDispatcherInfo&,
                                                btManifoldResult*) {
  const int n = cache_.childrenPerGrain;
  const btVector3* a = &cache_.centres[static_cast<std::size_t>(body0->getCollisionObject()->getUserIndex() * n)];
  const btVector3* b = &cache_.centres[static_cast<std::size_t>(body1->getCollisionObject()->getUserIndex() * n)];
  const double* radius = cache_.radii.data();
  const double bound = cache_.boundingRadius;
  for (ChildManifold& m : manifolds_) m.touched = false;
  const btVector3 originB = body1->getWorldTransform().getOrigin();
  const btVector3 originA = body0->getWorldTransform().getOrigin();
  const double window = cache_.reach;
  const double reach = 2.0 * bound + window;
  if ((originA - originB).length2() < reach * reach) {
    // Only children of each grain that reach into the other's bounding sphere can touch.
    int candidates[64];
    int count = 0;
    for (int j = 0; j < n; ++j) {
      const double toA = bound + radius[j] + window;
      if ((b[j] - originA).length2() < toA * toA) candidates[count++] = j;
    }
    for (int i = 0; i < n && count > 0; ++i) {
      const double toB = bound + radius[i] + window;
      if ((a[i] - originB).length2() >= toB * toB) continue;
      for (int c = 0; c < count; ++c) {
        const int j = candidates[c];
        const btVector3 d = a[i] - b[j];
        const double sum = radius[i] + radius[j] + window;
        const double dist2 = d.length2();
        if (dist2 >= sum * sum) continue;
        auto it = std::find_if(manifolds_.begin(), manifolds_.end(),
                               [&](const ChildManifold& m) { return m.childA == i && m.childB == j; });
        if (it == manifolds_.end()) {
          manifolds_.push_back({i, j, m_dispatcher->getNewManifold(body0->getCollisionObject(), body1->getCollisionObject()), true});
          it = manifolds_.end() - 1;
        }
        it->touched = true;
        const double dist = std::sqrt(dist2);
        const btVector3 normal = dist > 0.0 ? d / dist : btVector3(1, 0, 0);
        writePoint(it->manifold, normal, b[j] + normal * radius[j], dist - (radius[i] + radius[j]), i, j);
      }
    }
  }
  // Pairs that separated lose their manifold, as Bullet's own child algorithms do.
  auto end = std::remove_if(manifolds_.begin(), manifolds_.end(), [&](const ChildManifold& m) {
    if (m.touched) return false;
    m_dispatcher->releaseManifold(m.manifold);
    return true;
  });
  manifolds_.erase(end, manifolds_.end());
}

void SphereClumpPairAlgorithm::getAllContactManifolds(btManifoldArray& manifolds) {
  for (const ChildManifold& m : manifolds_) manifolds.push_back(m.manifold);
}

btCollisionAlgorithm* SphereClumpPairAlgorithm::CreateFunc::CreateCollisionAlgorithm(
    btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper*, const btCollisionObjectWrapper*) {
  void* memory = ci.m_dispatcher1->allocateCollisionAlgorithm(sizeof(SphereClumpPairAlgorithm));
  return new (memory) SphereClumpPairAlgorithm(ci, *cache);
}

SphereClumpContainerAlgorithm::~SphereClumpContainerAlgorithm() {
  for (btPersistentManifold* m : childManifolds_)
    if (m) m_dispatcher->releaseManifold(m);
}

void SphereClumpContainerAlgorithm::processCollision(const btCollisionObjectWrapper* body0,
                                                     const btCollisionObjectWrapper* body1, const btDispatcherInfo&,
                                                     btManifoldResult*) {
  const btCollisionObjectWrapper* grainWrap = swapped_ ? body1 : body0;
  const btCollisionObjectWrapper* containerWrap = swapped_ ? body0 : body1;
  const auto* container = static_cast<const ContainerShape*>(containerWrap->getCollisionShape());
  const int n = cache_.childrenPerGrain;
  const btVector3* children = &cache_.centres[static_cast<std::size_t>(grainWrap->getCollisionObject()->getUserIndex() * n)];
  childManifolds_.resize(static_cast<std::size_t>(n), nullptr);
  const btVector3 o = containerWrap->getWorldTransform().getOrigin();  // the container only translates
  const double floorZ = o.z() + container->floorZ();
  const bool lid = container->lidZ().has_value();
  const double lidZ = lid ? o.z() + *container->lidZ() : 0.0;
  for (int c = 0; c < n; ++c) {
    const btVector3& p = children[c];
    const double r = cache_.radii[static_cast<std::size_t>(c)];
    const double x = p.x() - o.x(), y = p.y() - o.y();
    const double rho = std::sqrt(x * x + y * y);
    const double window = cache_.reach;
    const double overlaps[3] = {rho + r - container->radius(), floorZ - (p.z() - r),
                                lid ? p.z() + r - lidZ : -window - 1.0};
    btPersistentManifold*& manifold = childManifolds_[static_cast<std::size_t>(c)];
    if (!(overlaps[0] > -window || overlaps[1] > -window || overlaps[2] > -window)) {
      if (manifold) {
        m_dispatcher->releaseManifold(manifold);
        manifold = nullptr;
      }
      continue;
    }
    // The manifold's body 0 is the grain, body 1 the container.
    if (!manifold) manifold = m_dispatcher->getNewManifold(grainWrap->getCollisionObject(), containerWrap->getCollisionObject());
    manifold->clearManifold();
    const btVector3 normals[3] = {rho > 0.0 ? btVector3(-x / rho, -y / rho, 0.0) : btVector3(1, 0, 0), btVector3(0, 0, 1),
                                  btVector3(0, 0, -1)};
    for (int w = 0; w < 3; ++w) {
      if (!(overlaps[w] > -window)) continue;
      // Normal from the container (B) towards the sphere (A); the point lies on the container surface.
      btManifoldPoint point(btVector3(0, 0, 0), btVector3(0, 0, 0), normals[w], -overlaps[w]);
      point.m_positionWorldOnB = p - normals[w] * (r - overlaps[w]);
      point.m_positionWorldOnA = point.m_positionWorldOnB - normals[w] * overlaps[w];
      point.m_index0 = c;
      point.m_index1 = w;
      point.m_partId0 = point.m_partId1 = -1;
      manifold->addManifoldPoint(point, true);
    }
  }
}

void SphereClumpContainerAlgorithm::getAllContactManifolds(btManifoldArray& manifolds) {
  for (btPersistentManifold* m : childManifolds_)
    if (m) manifolds.push_back(m);
}

btCollisionAlgorithm* SphereClumpContainerAlgorithm::CreateFunc::CreateCollisionAlgorithm(
    btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper*) {
  void* memory = ci.m_dispatcher1->allocateCollisionAlgorithm(sizeof(SphereClumpContainerAlgorithm));
  const bool swapped = body0->getCollisionShape()->getShapeType() == kContainerShapeType;
  return new (memory) SphereClumpContainerAlgorithm(ci, *cache, swapped);
}

}  // namespace interlock::engine::bullet
