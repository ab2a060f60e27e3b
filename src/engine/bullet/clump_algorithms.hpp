#pragma once
// Collision algorithms for grains (btCompoundShape of btSphereShape children), registered with
// the dispatcher in place of Bullet's generic compound algorithms.
//
// Why: Bullet's btCompoundCompoundCollisionAlgorithm keeps a hash map of child-pair algorithms
// and walks it every step to drop pairs whose AABBs separated, and grain-container pairs go
// through btCompoundCollisionAlgorithm's child tree; for compounds of spheres the exact test is
// cheaper than that culling (docs/performance.md). Both algorithms below test child spheres
// directly, with the shared kernels of contact/collision.hpp.
//
// Each grain pair keeps the child pairs within `ChildCache::skin` of touching when it last
// looked (a Verlet list per pair, in the order the full test visits them); it tests only those
// until the two grains' children may have moved by more than the skin minus the window's reach
// since then, and then looks again. How far a grain's children moved is bounded per grain, once
// a step, against a reference transform (ChildCache::track): the pair adds the bounds of now and
// of when it looked, which holds while neither grain changed its reference.
// The touching pairs found, and so the forces, are those of the full test, bit for bit.
//
// The Bullet design is kept: every touching child pair gets its own btPersistentManifold
// between the two bodies (created with getNewManifold, released when the pair separates),
// with one point (distance −δ, normal from B to A, point on B, child indices in m_index0 and
// m_index1), exactly what the stock path produces for touching spheres. Z and C are still
// counted from manifolds per body pair, from points at negative distance. Manifolds exist only
// for touching pairs and for pairs within the reach of the step's impulse window (a point at
// positive distance, as Bullet's own near points); the stock path also keeps empty ones.

#include <btBulletCollisionCommon.h>

#include <memory>
#include <vector>

namespace interlock::engine::bullet {

/// World positions of every grain's child spheres, filled once per collision detection by the
/// engine (not once per pair: a grain meets many pairs), indexed by the body's user index.
struct ChildCache {
  int childrenPerGrain = 0;
  std::vector<btVector3> centres;  ///< grain-major: centres[grain * childrenPerGrain + child]
  std::vector<double> radii;       ///< per child
  double boundingRadius = 0.0;     ///< of the grain about its origin
  /// How far apart two surfaces may be and still meet this step's impulse window (unit: m,
  /// contact::windowReach): pairs that close are given a manifold point at positive distance.
  double reach = 0.0;
  /// The skin of each grain pair's child candidates (unit: m; the scene's verlet_skin, as the
  /// DEM's neighbour list): child pairs further apart than it are not tested again until the
  /// two grains have moved enough to close it.
  double skin = 0.0;
  /// Per grain: a reference transform, how far its children may have moved since it (unit: m, a
  /// bound from the change of origin and basis), and how many times it was reset. `track`
  /// updates them; a grain whose bound passes skin/4 takes its current transform as the new
  /// reference (and its epoch changes), so that no bound exceeds skin/4 when the pairs look.
  /// Sized by the engine (any first reference is valid: the bound holds against any transform).
  std::vector<btTransform> reference;
  std::vector<double> moved;
  std::vector<unsigned> epoch;
  void track(int grain, const btTransform& now);
};

/// A grain's compound of child spheres whose broadphase box is the box of its bounding sphere,
/// grown by this step's window reach. btCompoundShape's own box is its local box rotated, whose
/// half-width along an axis is the local one times Σ_j |R_ij|: up to √3 and 1.5 on average
/// for a random orientation, about three times the volume, so three times the grain pairs the
/// broadphase hands the dispatcher (most of them with no child pair near). Every child sphere
/// lies inside the bounding sphere, so two children within the window's reach of each other
/// belong to grains whose boxes overlap: no pair the law needs is lost, and the engine sums
/// the contacts in a canonical order, so the bits do not depend on which other pairs exist.
/// Children and their transforms are btCompoundShape's (the clump algorithms and
/// fillChildCache read them).
class ClumpShape final : public btCompoundShape {
 public:
  ClumpShape(int children, const ChildCache& cache) : btCompoundShape(true, children), cache_(cache) {}
  void getAabb(const btTransform& t, btVector3& aabbMin, btVector3& aabbMax) const override {
    const double half = cache_.boundingRadius + cache_.reach;
    const btVector3 extent(half, half, half);
    aabbMin = t.getOrigin() - extent;
    aabbMax = t.getOrigin() + extent;
  }

 private:
  const ChildCache& cache_;
};

/// The dispatcher's near callback for these algorithms: Bullet's defaultNearCallback with
/// everything it does kept (needsCollision, the algorithm found once per pair and stored in it,
/// processCollision with the pair's two wrappers) but the btManifoldResult it builds for every
/// pair, which combines the bodies' friction and restitution for Bullet's own solver and which
/// these algorithms never read (they write their manifolds themselves). A continuous (time of
/// impact) query, which no step here asks for, goes to Bullet's own callback.
void clumpNearCallback(btBroadphasePair& pair, btCollisionDispatcher& dispatcher, const btDispatcherInfo& info);

/// Grain-grain: compound of spheres against compound of spheres.
class SphereClumpPairAlgorithm final : public btCollisionAlgorithm {
 public:
  SphereClumpPairAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, const ChildCache& cache)
      : btCollisionAlgorithm(ci), cache_(cache) {}
  ~SphereClumpPairAlgorithm() override;

  void processCollision(const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1,
                        const btDispatcherInfo& info, btManifoldResult* result) override;
  btScalar calculateTimeOfImpact(btCollisionObject*, btCollisionObject*, const btDispatcherInfo&,
                                 btManifoldResult*) override {
    return 1;
  }
  void getAllContactManifolds(btManifoldArray& manifolds) override;

  struct CreateFunc : public btCollisionAlgorithmCreateFunc {
    btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* body0,
                                                   const btCollisionObjectWrapper* body1) override;
    const ChildCache* cache = nullptr;
  };

 private:
  // The child pairs within the skin at the last look, with the two grains' epochs and bounds then.
  void findCandidates(const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1);
  bool candidatesValid(int grainA, int grainB) const;

  const ChildCache& cache_;
  struct ChildManifold {
    int childA, childB;
    btPersistentManifold* manifold;
    bool touched;
  };
  std::vector<ChildManifold> manifolds_;
  // On the heap: the dispatcher's pool gives every algorithm a fixed block (the size of Bullet's
  // largest own algorithm), and this class must stay within it.
  struct Look {
    unsigned epochA, epochB;  // the grains' reference epochs when the pair looked
    double movedA, movedB;    // and their bounds then (unit: m)
    std::vector<std::pair<int, int>> candidates;
  };
  std::unique_ptr<Look> look_;
};

/// Grain-container: each child sphere against the analytic cylinder, floor and lid
/// (ContainerShape), one manifold per touching child with one point per surface.
class SphereClumpContainerAlgorithm final : public btCollisionAlgorithm {
 public:
  SphereClumpContainerAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, const ChildCache& cache, bool swapped)
      : btCollisionAlgorithm(ci), cache_(cache), swapped_(swapped) {}
  ~SphereClumpContainerAlgorithm() override;

  void processCollision(const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1,
                        const btDispatcherInfo& info, btManifoldResult* result) override;
  btScalar calculateTimeOfImpact(btCollisionObject*, btCollisionObject*, const btDispatcherInfo&,
                                 btManifoldResult*) override {
    return 1;
  }
  void getAllContactManifolds(btManifoldArray& manifolds) override;

  struct CreateFunc : public btCollisionAlgorithmCreateFunc {
    btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* body0,
                                                   const btCollisionObjectWrapper* body1) override;
    const ChildCache* cache = nullptr;
  };

 private:
  const ChildCache& cache_;
  bool swapped_;  // body0 is the container
  std::vector<btPersistentManifold*> childManifolds_;  // per child, or null
};

}  // namespace interlock::engine::bullet
