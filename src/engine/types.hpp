#pragma once
// The plain types every layer shares: a grain's state, the container, a contact record. Header
// only, so that io and analysis can use them without linking an engine.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>

namespace interlock::engine {

using Vec3 = Eigen::Vector3d;
using Quat = Eigen::Quaterniond;

/// Kinematic state of one grain. Orientation rotates body-frame vectors (the frame in which
/// GrainShape::childCenters are given) into the world frame.
struct GrainState {
  Vec3 position = Vec3::Zero();         ///< centroid (unit: m)
  Quat orientation = Quat::Identity();  ///< body to world, unit quaternion
  Vec3 velocity = Vec3::Zero();         ///< (unit: m/s)
  Vec3 angularVelocity = Vec3::Zero();  ///< world frame (unit: rad/s)
};

/// An upright cylinder of axis z through the origin with a flat floor (and an optional lid).
/// The cylinder wall extends without bound above the floor.
struct ContainerSpec {
  double radius = 0.05;                 ///< inner radius (unit: m)
  double floorZ = 0.0;                  ///< floor height at rest (unit: m)
  std::optional<double> lidZ;           ///< lid height at rest (unit: m), if closed
};

/// Identifiers of wall "bodies" in contact records (grainB < 0).
enum WallId : int { kCylinderWall = -1, kFloor = -2, kLid = -3 };

/// One contact with real overlap, as the last force evaluation saw it.
struct ContactRecord {
  int grainA = 0;
  int grainB = 0;        ///< other grain, or a WallId (< 0)
  int childA = 0;
  int childB = 0;        ///< other child, or -1 for a wall
  double overlap = 0.0;  ///< δ > 0 (unit: m)
  Vec3 normal = Vec3::UnitZ();  ///< unit, from B to A
  Vec3 point = Vec3::Zero();    ///< (unit: m)
  double normalForce = 0.0;     ///< F_n on A along normal (unit: N)
  Vec3 tangentialForce = Vec3::Zero();  ///< on A (unit: N)
};

}  // namespace interlock::engine
