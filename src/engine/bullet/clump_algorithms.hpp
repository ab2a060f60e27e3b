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
// The Bullet design is kept: every touching child pair gets its own btPersistentManifold
// between the two bodies (created with getNewManifold, released when the pair separates),
// with one point (distance −δ, normal from B to A, point on B, child indices in m_index0 and
// m_index1), exactly what the stock path produces for touching spheres. Z and C are still
// counted from manifolds per body pair, from points at negative distance. Manifolds exist only
// for touching pairs and for pairs within the reach of the step's impulse window (a point at
// positive distance, as Bullet's own near points); the stock path also keeps empty ones.

#include <btBulletCollisionCommon.h>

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
};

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
  const ChildCache& cache_;
  struct ChildManifold {
    int childA, childB;
    btPersistentManifold* manifold;
    bool touched;
  };
  std::vector<ChildManifold> manifolds_;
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
