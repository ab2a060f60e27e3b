#pragma once
// The container as a Bullet collision shape with its own collision algorithm.
//
// Why not a triangle mesh or btCylinderShape: a mesh facets the cylinder (a 1e-9 m faceting
// error needs ~1e6 triangles around a 5 cm radius) and a sphere touching a triangle edge is
// reported by two triangles; a convex btCylinderShape is solid, so grains inside it would be
// "in contact" everywhere. Instead, ContainerShape describes the hollow cylinder, floor and lid
// analytically, and SphereClumpContainerAlgorithm (clump_algorithms.hpp, registered with the
// dispatcher) writes exactly one manifold point per child sphere per surface it overlaps,
// computed in closed form: no faceting, no double counting. The container-side shape
// identifier m_index is the wall: 0 cylinder, 1 floor, 2 lid.

#include <btBulletCollisionCommon.h>

#include <optional>

namespace interlock::engine::bullet {

/// A shape type Bullet itself never creates (CUSTOM_CONCAVE_SHAPE_TYPE), so the dispatcher
/// entry registered for it is ours alone.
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

}  // namespace interlock::engine::bullet
