#include "engine/bullet/clump_algorithms.hpp"

#include <algorithm>
#include <cmath>

#include "contact/collision.hpp"
#include "engine/bullet/container_shape.hpp"

namespace interlock::engine::bullet {
namespace {


Eigen::Vector3d toEigen(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }
btVector3 toBt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }

// One contact point (from the shared kernel, contact/collision.hpp) in Bullet's terms: distance
// −δ, normal on B, the point on B's surface and on A's. Written straight into the manifold:
// bypassing btManifoldResult::addContactPoint skips its material callbacks, friction-plane
// set-up and cache search, which matter only to Bullet's own solver; the manifold is rebuilt
// every step, so the local-space points (used only by refreshContactPoints) are not needed.
// A point already in a manifold (the pair touched at the last step too) is rewritten in place:
// the engine reads only these fields.
void writeTouch(const contact::Touch& touch, btManifoldPoint& point) {
  const btVector3 normal = toBt(touch.normal);
  point.m_normalWorldOnB = normal;
  point.m_distance1 = -touch.overlap;
  point.m_positionWorldOnB = toBt(touch.point + touch.normal * (0.5 * touch.overlap));
  point.m_positionWorldOnA = point.m_positionWorldOnB - normal * touch.overlap;
}

btManifoldPoint manifoldPoint(const contact::Touch& touch, int indexA, int indexB) {
  btManifoldPoint point(btVector3(0, 0, 0), btVector3(0, 0, 0), toBt(touch.normal), -touch.overlap);
  writeTouch(touch, point);
  point.m_index0 = indexA;
  point.m_index1 = indexB;
  point.m_partId0 = point.m_partId1 = -1;
  return point;
}

// How far any child of a grain can have moved since the transform `then`: the origin's
// displacement plus the basis's change (Frobenius norm, which bounds the rotation of any lever)
// times the bounding radius.
double childDisplacementBound(const btTransform& now, const btTransform& then, double lever) {
  double basis2 = 0.0;
  for (int r = 0; r < 3; ++r) basis2 += (now.getBasis()[r] - then.getBasis()[r]).length2();
  return (now.getOrigin() - then.getOrigin()).length() + std::sqrt(basis2) * lever;
}

}  // namespace

btPersistentManifold* ClumpDispatcher::getNewManifold(const btCollisionObject* body0, const btCollisionObject* body1) {
  std::lock_guard<std::mutex> lock(pool_);
  return btCollisionDispatcher::getNewManifold(body0, body1);
}

void ClumpDispatcher::releaseManifold(btPersistentManifold* manifold) {
  std::lock_guard<std::mutex> lock(pool_);
  btCollisionDispatcher::releaseManifold(manifold);
}

void ClumpDispatcher::createAlgorithms(btOverlappingPairCache* pairs) {
  btBroadphasePairArray& array = pairs->getOverlappingPairArray();
  for (int p = 0; p < array.size(); ++p) {
    btBroadphasePair& pair = array[p];
    if (pair.m_algorithm) continue;
    auto* a = static_cast<btCollisionObject*>(pair.m_pProxy0->m_clientObject);
    auto* b = static_cast<btCollisionObject*>(pair.m_pProxy1->m_clientObject);
    if (!needsCollision(a, b)) continue;
    btCollisionObjectWrapper wrapA(nullptr, a->getCollisionShape(), a, a->getWorldTransform(), -1, -1);
    btCollisionObjectWrapper wrapB(nullptr, b->getCollisionShape(), b, b->getWorldTransform(), -1, -1);
    pair.m_algorithm = findAlgorithm(&wrapA, &wrapB, nullptr, BT_CONTACT_POINT_ALGORITHMS);
  }
}

GrainAlgorithm::GrainAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, ChildCache& cache,
                               const btCollisionObject* body0, const btCollisionObject* body1, int grain)
    : btCollisionAlgorithm(ci), cache_(cache), body0_(body0), body1_(body1), grain_(grain) {
  cache_.byGrain[static_cast<std::size_t>(grain_)].push_back(this);
}

GrainAlgorithm::~GrainAlgorithm() {
  std::vector<GrainAlgorithm*>& mine = cache_.byGrain[static_cast<std::size_t>(grain_)];
  auto it = std::find(mine.begin(), mine.end(), this);
  if (it != mine.end()) {
    *it = mine.back();
    mine.pop_back();
  }
}

void GrainAlgorithm::process(const btDispatcherInfo& info) {
  btCollisionObjectWrapper wrapA(nullptr, body0_->getCollisionShape(), body0_, body0_->getWorldTransform(), -1, -1);
  btCollisionObjectWrapper wrapB(nullptr, body1_->getCollisionShape(), body1_, body1_->getWorldTransform(), -1, -1);
  processCollision(&wrapA, &wrapB, info, nullptr);
}

SphereClumpPairAlgorithm::~SphereClumpPairAlgorithm() {
  for (const ChildManifold& m : manifolds_) m_dispatcher->releaseManifold(m.manifold);
}

void ChildCache::track(int grain, const btTransform& now) {
  const std::size_t g = static_cast<std::size_t>(grain);
  moved[g] = childDisplacementBound(now, reference[g], boundingRadius);
  if (moved[g] > 0.25 * skin) {
    reference[g] = now;
    moved[g] = 0.0;
    ++epoch[g];
  }
}

// |x(now) - x(looked)| <= |x(now) - ref| + |ref - x(looked)| for every child, while the reference is the same.
bool SphereClumpPairAlgorithm::candidatesValid(int grainA, int grainB) const {
  if (!look_) return false;
  const std::size_t a = static_cast<std::size_t>(grainA), b = static_cast<std::size_t>(grainB);
  if (cache_.epoch[a] != look_->epochA || cache_.epoch[b] != look_->epochB) return false;
  return cache_.moved[a] + look_->movedA + cache_.moved[b] + look_->movedB + cache_.reach < cache_.skin;
}

void SphereClumpPairAlgorithm::findCandidates(const btCollisionObjectWrapper* body0,
                                              const btCollisionObjectWrapper* body1) {
  const int n = cache_.childrenPerGrain;
  const btVector3* a = &cache_.centres[static_cast<std::size_t>(body0->getCollisionObject()->getUserIndex() * n)];
  const btVector3* b = &cache_.centres[static_cast<std::size_t>(body1->getCollisionObject()->getUserIndex() * n)];
  const double* radius = cache_.radii.data();
  const double bound = cache_.boundingRadius;
  const btVector3 originB = body1->getWorldTransform().getOrigin();
  const btVector3 originA = body0->getWorldTransform().getOrigin();
  // The skin, and at least the window's reach of this step (a skin thinner than the reach is
  // renewed every step, and must still hold every pair the window meets).
  const double skin = cache_.skin + cache_.reach;
  if (!look_) look_ = std::make_unique<Look>();
  const std::size_t ga = static_cast<std::size_t>(body0->getCollisionObject()->getUserIndex());
  const std::size_t gb = static_cast<std::size_t>(body1->getCollisionObject()->getUserIndex());
  look_->epochA = cache_.epoch[ga];
  look_->epochB = cache_.epoch[gb];
  look_->movedA = cache_.moved[ga];
  look_->movedB = cache_.moved[gb];
  std::vector<std::pair<int, int>>& candidates = look_->candidates;
  candidates.clear();
  const double reach = 2.0 * bound + skin;
  if ((originA - originB).length2() >= reach * reach) return;
  // Only children of each grain that reach into the other's bounding sphere can touch.
  int near[64];
  int count = 0;
  for (int j = 0; j < n; ++j) {
    const double toA = bound + radius[j] + skin;
    if ((b[j] - originA).length2() < toA * toA) near[count++] = j;
  }
  for (int i = 0; i < n && count > 0; ++i) {
    const double toB = bound + radius[i] + skin;
    if ((a[i] - originB).length2() >= toB * toB) continue;
    for (int c = 0; c < count; ++c) {
      const int j = near[c];
      const double touch = radius[i] + radius[j] + skin;
      if ((a[i] - b[j]).length2() < touch * touch) candidates.emplace_back(i, j);
    }
  }
}

void SphereClumpPairAlgorithm::processCollision(const btCollisionObjectWrapper* body0,
                                                const btCollisionObjectWrapper* body1, const btDispatcherInfo&,
                                                btManifoldResult*) {
  if (!candidatesValid(body0->getCollisionObject()->getUserIndex(), body1->getCollisionObject()->getUserIndex()))
    findCandidates(body0, body1);
  const int n = cache_.childrenPerGrain;
  const btVector3* a = &cache_.centres[static_cast<std::size_t>(body0->getCollisionObject()->getUserIndex() * n)];
  const btVector3* b = &cache_.centres[static_cast<std::size_t>(body1->getCollisionObject()->getUserIndex() * n)];
  const double* radius = cache_.radii.data();
  const double window = cache_.reach;
  for (ChildManifold& m : manifolds_) m.touched = false;
  for (const auto& [i, j] : look_->candidates) {
    contact::Touch touch;
    if (!contact::sphereSphere(toEigen(a[i]), radius[i], toEigen(b[j]), radius[j], window, touch)) continue;
    auto it = std::find_if(manifolds_.begin(), manifolds_.end(),
                           [&](const ChildManifold& m) { return m.childA == i && m.childB == j; });
    if (it == manifolds_.end()) {
      manifolds_.push_back({i, j, m_dispatcher->getNewManifold(body0->getCollisionObject(), body1->getCollisionObject()), true});
      it = manifolds_.end() - 1;
    }
    it->touched = true;
    if (it->manifold->getNumContacts() == 1) {
      writeTouch(touch, it->manifold->getContactPoint(0));
    } else {
      it->manifold->clearManifold();
      it->manifold->addManifoldPoint(manifoldPoint(touch, i, j), true);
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

void SphereClumpPairAlgorithm::appendManifolds(std::vector<const btPersistentManifold*>& out) const {
  for (const ChildManifold& m : manifolds_) out.push_back(m.manifold);
}

btCollisionAlgorithm* SphereClumpPairAlgorithm::CreateFunc::CreateCollisionAlgorithm(
    btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1) {
  void* memory = ci.m_dispatcher1->allocateCollisionAlgorithm(sizeof(SphereClumpPairAlgorithm));
  const btCollisionObject* a = body0->getCollisionObject();
  const btCollisionObject* b = body1->getCollisionObject();
  return new (memory) SphereClumpPairAlgorithm(ci, *cache, a, b, std::min(a->getUserIndex(), b->getUserIndex()));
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
  contact::Walls walls;  // at the container's current pose
  walls.radius = container->radius();
  walls.floorZ = o.z() + container->floorZ();
  walls.lid = container->lidZ().has_value();
  walls.lidZ = walls.lid ? o.z() + *container->lidZ() : 0.0;
  const double window = cache_.reach;
  // A grain whose bounding sphere clears every wall by the window's reach has no child there
  // either (most of a pile): its manifolds, if it had any, go as the loop below would release them.
  const btVector3& origin = grainWrap->getWorldTransform().getOrigin();
  const Eigen::Vector3d centre(origin.x() - o.x(), origin.y() - o.y(), origin.z());
  if (!contact::nearWalls(centre, cache_.boundingRadius, window, walls)) {
    for (btPersistentManifold*& manifold : childManifolds_) {
      if (!manifold) continue;
      m_dispatcher->releaseManifold(manifold);
      manifold = nullptr;
    }
    return;
  }
  for (int c = 0; c < n; ++c) {
    // The kernel's axis passes through the origin: the sphere relative to the container's axis.
    const Eigen::Vector3d p(children[c].x() - o.x(), children[c].y() - o.y(), children[c].z());
    const double r = cache_.radii[static_cast<std::size_t>(c)];
    const contact::WallOverlaps overlaps = contact::wallOverlaps(p, r, walls);
    btPersistentManifold*& manifold = childManifolds_[static_cast<std::size_t>(c)];
    if (!(overlaps.overlap[0] > -window || overlaps.overlap[1] > -window || overlaps.overlap[2] > -window)) {
      if (manifold) {
        m_dispatcher->releaseManifold(manifold);
        manifold = nullptr;
      }
      continue;
    }
    // The manifold's body 0 is the grain, body 1 the container; the point's index 1 the wall slot.
    if (!manifold) manifold = m_dispatcher->getNewManifold(grainWrap->getCollisionObject(), containerWrap->getCollisionObject());
    manifold->clearManifold();
    for (int w = 0; w < 3; ++w) {
      if (!(overlaps.overlap[static_cast<std::size_t>(w)] > -window)) continue;
      contact::Touch touch = contact::wallTouch(p, r, overlaps, w);
      touch.point += Eigen::Vector3d(o.x(), o.y(), 0.0);
      manifold->addManifoldPoint(manifoldPoint(touch, c, w), true);
    }
  }
}

void SphereClumpContainerAlgorithm::getAllContactManifolds(btManifoldArray& manifolds) {
  for (btPersistentManifold* m : childManifolds_)
    if (m) manifolds.push_back(m);
}

void SphereClumpContainerAlgorithm::appendManifolds(std::vector<const btPersistentManifold*>& out) const {
  for (btPersistentManifold* m : childManifolds_)
    if (m) out.push_back(m);
}

btCollisionAlgorithm* SphereClumpContainerAlgorithm::CreateFunc::CreateCollisionAlgorithm(
    btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1) {
  void* memory = ci.m_dispatcher1->allocateCollisionAlgorithm(sizeof(SphereClumpContainerAlgorithm));
  const bool swapped = body0->getCollisionShape()->getShapeType() == kContainerShapeType;
  const btCollisionObject* grain = (swapped ? body1 : body0)->getCollisionObject();
  return new (memory) SphereClumpContainerAlgorithm(ci, *cache, body0->getCollisionObject(), body1->getCollisionObject(),
                                                    grain->getUserIndex(), swapped);
}

}  // namespace interlock::engine::bullet
