#include "engine/bullet/container_shape.hpp"

#include <cmath>

namespace interlock::engine::bullet {

ContainerShape::ContainerShape(double radius, double floorZ, std::optional<double> lidZ)
    : radius_(radius), floorZ_(floorZ), lidZ_(lidZ) {
  m_shapeType = kContainerShapeType;
}

void ContainerShape::getAabb(const btTransform& t, btVector3& aabbMin, btVector3& aabbMax) const {
  // The wall is unbounded above unless there is a lid; 1 km stands in for "unbounded".
  const btVector3 o = t.getOrigin();
  const double top = lidZ_ ? *lidZ_ : 1000.0;
  aabbMin = btVector3(o.x() - radius_ - 1.0, o.y() - radius_ - 1.0, o.z() + floorZ_ - 1.0);
  aabbMax = btVector3(o.x() + radius_ + 1.0, o.y() + radius_ + 1.0, o.z() + top + 1.0);
}

ContainerSphereAlgorithm::ContainerSphereAlgorithm(const btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* sphere,
                                                   const btCollisionObjectWrapper* container, bool swapped)
    : btCollisionAlgorithm(ci), swapped_(swapped) {
  manifold_ = m_dispatcher->getNewManifold(sphere->getCollisionObject(), container->getCollisionObject());
}

ContainerSphereAlgorithm::~ContainerSphereAlgorithm() {
  if (manifold_) m_dispatcher->releaseManifold(manifold_);
}

void ContainerSphereAlgorithm::processCollision(const btCollisionObjectWrapper* body0,
                                                const btCollisionObjectWrapper* body1, const btDispatcherInfo&,
                                                btManifoldResult* result) {
  const btCollisionObjectWrapper* sphereWrap = swapped_ ? body1 : body0;
  const btCollisionObjectWrapper* containerWrap = swapped_ ? body0 : body1;
  const auto* sphere = static_cast<const btSphereShape*>(sphereWrap->getCollisionShape());
  const auto* container = static_cast<const ContainerShape*>(containerWrap->getCollisionShape());
  result->setPersistentManifold(manifold_);
  manifold_->clearManifold();

  const btVector3 c = sphereWrap->getWorldTransform().getOrigin();
  const btVector3 o = containerWrap->getWorldTransform().getOrigin();  // the container only translates
  const double r = sphere->getRadius();
  const double x = c.x() - o.x(), y = c.y() - o.y();
  const double rho = std::hypot(x, y);
  const bool containerIsBody0 = result->getBody0Internal() == containerWrap->getCollisionObject();
  // Normal from the container (B) towards the sphere (A); the point lies on the container surface.
  auto add = [&](int wall, const btVector3& normal, double overlap) {
    if (!(overlap > 0.0)) return;
    if (containerIsBody0) {
      result->setShapeIdentifiersA(-1, wall);
    } else {
      result->setShapeIdentifiersB(-1, wall);
    }
    const btVector3 onContainer = c - normal * (r - overlap);
    result->addContactPoint(normal, onContainer, -overlap);
  };
  add(0, rho > 0.0 ? btVector3(-x / rho, -y / rho, 0.0) : btVector3(1, 0, 0), rho + r - container->radius());
  add(1, btVector3(0, 0, 1), o.z() + container->floorZ() - (c.z() - r));
  if (container->lidZ()) add(2, btVector3(0, 0, -1), c.z() + r - (o.z() + *container->lidZ()));
}

btCollisionAlgorithm* ContainerSphereAlgorithm::CreateFunc::CreateCollisionAlgorithm(
    btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper* body0,
    const btCollisionObjectWrapper* body1) {
  void* memory = ci.m_dispatcher1->allocateCollisionAlgorithm(sizeof(ContainerSphereAlgorithm));
  const bool swapped = body0->getCollisionShape()->getShapeType() == kContainerShapeType;
  return swapped ? new (memory) ContainerSphereAlgorithm(ci, body1, body0, true)
                 : new (memory) ContainerSphereAlgorithm(ci, body0, body1, false);
}

}  // namespace interlock::engine::bullet
