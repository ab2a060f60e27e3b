#pragma once
// The container as a Bullet collision shape with its own collision algorithm.
//
// Why not a triangle mesh or btCylinderShape: a mesh facets the cylinder (a 1e-9 m faceting
// error needs ~1e6 triangles around a 5 cm radius) and a sphere touching a triangle edge is
// reported by two triangles; a convex btCylinderShape is solid, so grains inside it would be
// "in contact" everywhere. Instead, ContainerShape describes the hollow cylinder, floor and lid
// analytically, and ContainerSphereAlgorithm (registered with the dispatcher for sphere
// children) writes exactly one manifold point per child sphere per surface it overlaps,
// computed in closed form: no faceting, no double counting.
//
// The algorithm owns one btPersistentManifold per (child sphere, container) pair, like
// Bullet's own sphere-sphere algorithm, and clears it every step (btSphereSphereCollisionAlgorithm
// does the same with CLEAR_MANIFOLD). The container-side shape identifier m_index is the wall:
// 0 cylinder, 1 floor, 2 lid.

#include <btBulletCollisionCommon.h>

#include <optional>

namespace interlock::engine::bullet {

/// CUSTOM_CONCAVE_SHAPE_TYPE: the compound algorithm then hands each child to findAlgorithm,
/// which finds the algorithm registered below.
inline constexpr int kContainerShapeType = CUSTOM_CONCAVE_SHAPE_TYPE;

class ContainerShape final : public btCollisionShape {
 public:
  ContainerShape(double radius, double floorZ, std::optional<double> lidZ);

  double radius() const { return radius_; }
  double floorZ() const { return floorZ_; }
  const std::optional<double>& lidZ() const { return lidZ_; }

  void getAabb(const btTransform& t, btVector3& aabbMin, btVector3& aabbMax) const override;
  void setLocalScaling(const btVector3& scaling) override { scaling_ = scaling; }
  const btVector3& getLocalScaling() const override { return scaling_; }
  void calculateLocalInertia(btScalar, btVector3& inertia) const override { inertia.setZero(); }
  const char* getName() const override { return "InterlockContainer"; }
  void setMargin(btScalar margin) override { margin_ = margin; }
  btScalar getMargin() const override { return margin_; }

 private:
  double radius_, floorZ_;
  std::optional<double> lidZ_;
  btVector3 scaling_{1, 1, 1};
  btScalar margin_ = 0;
};

class ContainerSphereAlgorithm final : public btCollisionAlgorithm {
 public:
  ContainerSphereAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper* sphere,
                           const btCollisionObjectWrapper* container, bool swapped);
  ~ContainerSphereAlgorithm() override;

  void processCollision(const btCollisionObjectWrapper* body0, const btCollisionObjectWrapper* body1,
                        const btDispatcherInfo& info, btManifoldResult* result) override;
  btScalar calculateTimeOfImpact(btCollisionObject*, btCollisionObject*, const btDispatcherInfo&,
                                 btManifoldResult*) override {
    return 1;
  }
  void getAllContactManifolds(btManifoldArray& manifolds) override {
    if (manifold_) manifolds.push_back(manifold_);
  }

  struct CreateFunc : public btCollisionAlgorithmCreateFunc {
    btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* body0,
                                                   const btCollisionObjectWrapper* body1) override;
  };

 private:
  btPersistentManifold* manifold_ = nullptr;
  bool swapped_ = false;  // body0 is the container
};

}  // namespace interlock::engine::bullet
