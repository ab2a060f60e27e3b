#include "engine/bullet/container_shape.hpp"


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

}  // namespace interlock::engine::bullet
