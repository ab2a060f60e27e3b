#include "protocol/world_builder.hpp"

#include <cmath>
#include <sstream>

#include "contact/collision.hpp"
#include "protocol/placement.hpp"

namespace interlock::protocol {

engine::WorldSpec buildWorld(const scene::Scene& scene, const std::function<void(std::size_t, double)>& placementProgress) {
  engine::WorldSpec w;
  const char* shapeKey = !scene.grain.spheres.empty() ? "spheres" : scene.grain.armRatio ? "arm_ratio" : "sphericity";
  try {
    if (!scene.grain.spheres.empty()) {
      std::vector<geometry::Sphere> spheres;
      for (const auto& s : scene.grain.spheres) spheres.push_back({Eigen::Vector3d(s[0], s[1], s[2]), s[3]});
      const bool scaled = scene.grain.spheresUnit == "diameters";
      w.shape = geometry::makeGrainFromSpheres(spheres, scaled ? std::optional<double>(scene.grain.diameter) : std::nullopt);
    } else {
      w.shape = scene.grain.armRatio ? geometry::makeGrainFromArmRatio(*scene.grain.armRatio, scene.grain.diameter)
                                     : geometry::makeGrainFromSphericity(*scene.grain.sphericity, scene.grain.diameter);
    }
  } catch (const std::invalid_argument& e) {
    throw scene::SceneError(scene.origin(std::string("grain.") + shapeKey) + ": [grain] " + shapeKey + ": " + e.what());
  }
  w.density = scene.grain.density;
  if (scene.container) {
    if (scene.container->radius <= 1.05 * w.shape.boundingRadius) {
      std::ostringstream os;
      os << scene.origin("container.radius") << ": [container] radius: " << scene.container->radius
         << " m is too narrow for the grain (bounding radius " << w.shape.boundingRadius << " m)";
      throw scene::SceneError(os.str());
    }
    w.container = engine::ContainerSpec{scene.container->radius, scene.container->floorZ, scene.container->lidZ};
  }
  if (scene.gravity) w.gravity = engine::Vec3(0, 0, -scene.gravity->acceleration);
  w.law = scene.contact;
  w.threads = static_cast<int>(scene.integration.threads);
  w.adaptiveThreads = scene.integration.adaptiveThreads;
  w.verletSkin = scene.integration.verletSkin;
  if (scene.fill) {
    if (!scene.container) throw scene::SceneError(scene.fileName + ": [fill] needs a [container] to fill");
    PlacementSettings p;
    p.grains = static_cast<std::size_t>(scene.fill->count);
    p.columnRadius = scene.container->radius - 1.01 * w.shape.boundingRadius;
    p.baseHeight = scene.container->floorZ + 1.05 * w.shape.boundingRadius;
    p.clearance = scene.fill->clearance;
    p.seed = scene.run.seed;
    p.progress = placementProgress;
    w.grains = randomColumn(w.shape, p);
    if (scene.container->lidZ) {
      double top = 0.0;
      for (const auto& g : w.grains) top = std::max(top, g.position.z() + w.shape.boundingRadius);
      if (top > *scene.container->lidZ)
        throw scene::SceneError(scene.origin("container.lid_z") + ": [container] lid_z: the fill column does not fit under the lid");
    }
  }
  for (std::size_t index = 0; index < scene.grains.size(); ++index) {
    const scene::ExplicitGrain& g = scene.grains[index];
    engine::GrainState s;
    s.position = engine::Vec3(g.position[0], g.position[1], g.position[2]);
    s.orientation = engine::Quat(g.orientation[0], g.orientation[1], g.orientation[2], g.orientation[3]);
    s.velocity = engine::Vec3(g.velocity[0], g.velocity[1], g.velocity[2]);
    s.angularVelocity = engine::Vec3(g.angularVelocity[0], g.angularVelocity[1], g.angularVelocity[2]);
    // A grain placed through a wall is bad input, not something to move quietly.
    if (const char* where = w.container ? outsideContainer(w.shape, s, *w.container) : nullptr) {
      std::ostringstream os;
      os << scene.fileName << ": [[grains]] number " << index + 1 << " (position " << s.position.transpose() << ") "
         << where << " of the container";
      throw scene::SceneError(os.str());
    }
    w.grains.push_back(s);
  }
  return w;
}

const char* outsideContainer(const geometry::GrainShape& shape, const engine::GrainState& state,
                             const engine::ContainerSpec& container, double tolerance) {
  const Eigen::Matrix3d rotation = state.orientation.normalized().toRotationMatrix();
  contact::Walls walls;
  walls.radius = container.radius;
  walls.floorZ = container.floorZ;
  walls.lid = container.lidZ.has_value();
  walls.lidZ = container.lidZ.value_or(0.0);
  for (std::size_t c = 0; c < shape.childCenters.size(); ++c) {
    const engine::Vec3 p = state.position + rotation * shape.childCenters[c];
    const contact::WallOverlaps o = contact::wallOverlaps(p, shape.childRadii[c], walls);
    if (o.overlap[contact::kCylinderSlot] > tolerance) return "reaches through the cylinder wall";
    if (o.overlap[contact::kFloorSlot] > tolerance) return "reaches below the floor";
    if (o.overlap[contact::kLidSlot] > tolerance) return "reaches above the lid";
  }
  return nullptr;
}

double timeStep(const scene::Scene& scene, const engine::WorldSpec& world) {
  // Each contact model declares its own limit (contact/models.hpp): the normal spring t_c of the
  // smallest effective mass; the viscous tangential force none (it is integrated implicitly,
  // contact::tangentialForce, stable for any k_t dt); a tangential spring its half period.
  const contact::StepLimit limit = contact::stepLimit(world.law, engine::contactMasses(world));
  const char* key = scene.run.dt ? "[run] dt" : "[integration] dt_fraction";
  const double dt = scene.run.dt ? *scene.run.dt : limit.timeScale / scene.integration.dtFraction;
  if (scene.run.dt && dt >= limit.stabilityLimit) {
    std::ostringstream os;
    os << scene.fileName << ": " << key << ": " << dt << " s is beyond the stability limit " << limit.stabilityLimit
       << " s of the explicit scheme (the contact models' smallest; their time scale " << limit.timeScale
       << " s); use dt <= " << limit.timeScale / 10.0 << " s, a tenth of it";
    throw scene::SceneError(os.str());
  }
  return dt;
}

}  // namespace interlock::protocol
