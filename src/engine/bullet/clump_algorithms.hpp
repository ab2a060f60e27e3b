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
#include <mutex>
#include <vector>

namespace interlock::engine::bullet {

class GrainAlgorithm;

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
  /// Per grain: the clump algorithms it owns (GrainAlgorithm), in no particular order.
  std::vector<std::vector<GrainAlgorithm*>> byGrain;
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

/// Bullet's dispatcher with what the engine's parallel pair pass needs: the manifold pool guarded
/// (the clump algorithms create and release manifolds from the pass's threads, and Debian's
/// Bullet, built without BT_THREADSAFE, guards neither its pool allocators nor its manifold
/// array), and the algorithms of pairs new to the broadphase created on one thread (the
/// algorithm pool is not thread safe either). Bullet's own dispatchAllCollisionPairs is not
/// called: the engine walks the algorithms grain by grain (GrainAlgorithm), so that a pair is
/// processed on the thread that owns its lower-indexed grain, every step (docs/bullet.md,
/// "Threads"). Each pair writes only its own manifolds; the order of the dispatcher's manifold
/// array depends on the threads (manifolds created and released under the lock), and the engine
/// never reads it as an order.
class ClumpDispatcher final : public btCollisionDispatcher {
 public:
  explicit ClumpDispatcher(btCollisionConfiguration* configuration) : btCollisionDispatcher(configuration) {}
  btPersistentManifold* getNewManifold(const btCollisionObject* body0, const btCollisionObject* body1) override;
  void releaseManifold(btPersistentManifold* manifold) override;
  /// Every overlapping pair without an algorithm gets one (Bullet's needsCollision and
  /// findAlgorithm, as its defaultNearCallback does); the clump algorithms register themselves
  /// with their grain (ChildCache::byGrain).
  void createAlgorithms(btOverlappingPairCache* pairs);

 private:
  std::mutex pool_;
};

/// A clump algorithm of one grain: of a grain pair, the lower-indexed grain's; of a grain and the
/// container, the grain's. It keeps the pair's two bodies (in the broadphase pair's order, the
/// order of its manifolds) and is listed under its grain in ChildCache::byGrain from its
/// creation to its destruction (both on one thread: findAlgorithm, and the broadphase's removal
/// of the pair or the world's end).
class GrainAlgorithm : public btCollisionAlgorithm {
 public:
  GrainAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, ChildCache& cache, const btCollisionObject* body0,
                 const btCollisionObject* body1, int grain);
  ~GrainAlgorithm() override;
  /// Bullet's processCollision with the pair's bodies at their current transforms.
  void process(const btDispatcherInfo& info);
  /// Appends the manifolds it holds now to `out`, in its own order (the engine reads their points).
  virtual void appendManifolds(std::vector<const btPersistentManifold*>& out) const = 0;
  btScalar calculateTimeOfImpact(btCollisionObject*, btCollisionObject*, const btDispatcherInfo&,
                                 btManifoldResult*) override {
    return 1;
  }

 protected:
  ChildCache& cache_;

 private:
  const btCollisionObject* body0_;
  const btCollisionObject* body1_;
  int grain_;
};

/// Grain-grain: compound of spheres against compound of spheres.
class SphereClumpPairAlgorithm final : public GrainAlgorithm {
 public:
  using GrainAlgorithm::GrainAlgorithm;
  ~SphereClumpPairAlgorithm() override;

  void processCollision(const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1,
                        const btDispatcherInfo& info, btManifoldResult* result) override;
  void getAllContactManifolds(btManifoldArray& manifolds) override;
  void appendManifolds(std::vector<const btPersistentManifold*>& out) const override;

  struct CreateFunc : public btCollisionAlgorithmCreateFunc {
    btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* body0,
                                                   const btCollisionObjectWrapper* body1) override;
    ChildCache* cache = nullptr;
  };

 private:
  // The child pairs within the skin at the last look, with the two grains' epochs and bounds then.
  void findCandidates(const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1);
  bool candidatesValid(int grainA, int grainB) const;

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
class SphereClumpContainerAlgorithm final : public GrainAlgorithm {
 public:
  SphereClumpContainerAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, ChildCache& cache,
                                const btCollisionObject* body0, const btCollisionObject* body1, int grain, bool swapped)
      : GrainAlgorithm(ci, cache, body0, body1, grain), swapped_(swapped) {}
  ~SphereClumpContainerAlgorithm() override;

  void processCollision(const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1,
                        const btDispatcherInfo& info, btManifoldResult* result) override;
  void getAllContactManifolds(btManifoldArray& manifolds) override;
  void appendManifolds(std::vector<const btPersistentManifold*>& out) const override;

  struct CreateFunc : public btCollisionAlgorithmCreateFunc {
    btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* body0,
                                                   const btCollisionObjectWrapper* body1) override;
    ChildCache* cache = nullptr;
  };

 private:
  bool swapped_;  // body0 is the container
  std::vector<btPersistentManifold*> childManifolds_;  // per child, or null
};

}  // namespace interlock::engine::bullet
