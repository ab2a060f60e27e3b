#pragma once
// The geometry of a contact, as the law wants it: pure kernels for a sphere against a sphere
// and a sphere against the container's walls. Both engines' collision detection and the
// analysis's recount call exactly these, so the three cannot disagree on what "touching" is.
//
// Conventions (those of contact_law.hpp): the overlap δ is positive when the bodies
// interpenetrate and negative while apart; the unit normal points from B (or the wall)
// towards A; the contact point is the middle of the overlap, on the line of centres.

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <limits>

namespace interlock::contact {

/// One sphere-sphere or sphere-wall contact.
struct Touch {
  double overlap = 0.0;                              ///< δ (unit: m), < 0 while apart
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(); ///< unit, from B towards A
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< mid-overlap (unit: m)
};

/// Sphere A (centre a, radius ra) against sphere B (b, rb): false if they are further apart than
/// `reach` (δ <= -reach), else true with `out` set. Coincident centres get the normal +x.
inline bool sphereSphere(const Eigen::Vector3d& a, double ra, const Eigen::Vector3d& b, double rb, double reach,
                         Touch& out) {
  const Eigen::Vector3d d = a - b;
  const double dist2 = d.squaredNorm();
  const double touch = ra + rb + reach;
  if (dist2 >= touch * touch) return false;
  const double dist = std::sqrt(dist2);
  out.overlap = ra + rb - dist;
  out.normal = dist > 0.0 ? Eigen::Vector3d(d / dist) : Eigen::Vector3d::UnitX();
  out.point = b + out.normal * (rb - 0.5 * out.overlap);
  return true;
}

/// The container's walls at their current pose: an upright cylinder about the z axis through
/// the origin, a floor and an optional lid.
struct Walls {
  double radius = 0.0;   ///< cylinder's inner radius (unit: m)
  double floorZ = 0.0;   ///< (unit: m)
  bool lid = false;
  double lidZ = 0.0;     ///< (unit: m), if lid
};

/// Wall slots in the order every engine keeps them.
enum WallSlot : int { kCylinderSlot = 0, kFloorSlot = 1, kLidSlot = 2 };

/// A sphere (centre p, radius r) against the three walls: the overlap with each (−∞ for an
/// absent lid), and the sphere's distance from the axis, which `wallTouch` needs.
struct WallOverlaps {
  std::array<double, 3> overlap{};  ///< (unit: m), by WallSlot
  double rho = 0.0;                 ///< distance of p from the axis (unit: m)
};

inline WallOverlaps wallOverlaps(const Eigen::Vector3d& p, double r, const Walls& walls) {
  WallOverlaps o;
  o.rho = std::sqrt(p.x() * p.x() + p.y() * p.y());
  o.overlap = {o.rho + r - walls.radius, walls.floorZ - (p.z() - r),
               walls.lid ? p.z() + r - walls.lidZ : -std::numeric_limits<double>::infinity()};
  return o;
}

/// Whether a sphere (centre p, radius r) comes within `reach` of any wall: false means no sphere
/// inside it can touch one (the engines' test for a grain's bounding sphere before its children).
inline bool nearWalls(const Eigen::Vector3d& p, double r, double reach, const Walls& walls) {
  const double bound = r + reach;
  return std::sqrt(p.x() * p.x() + p.y() * p.y()) + bound > walls.radius || p.z() - bound < walls.floorZ ||
         (walls.lid && p.z() + bound > walls.lidZ);
}

/// The contact of the sphere (p, r) with wall `slot`, given its overlaps. The cylinder's normal
/// points inwards (+x for a sphere on the axis).
inline Touch wallTouch(const Eigen::Vector3d& p, double r, const WallOverlaps& o, int slot) {
  Touch t;
  t.overlap = o.overlap[static_cast<std::size_t>(slot)];
  if (slot == kCylinderSlot) {
    t.normal = o.rho > 0.0 ? Eigen::Vector3d(-p.x() / o.rho, -p.y() / o.rho, 0.0) : Eigen::Vector3d::UnitX();
  } else {
    t.normal = Eigen::Vector3d(0.0, 0.0, slot == kFloorSlot ? 1.0 : -1.0);
  }
  t.point = p - t.normal * (r - 0.5 * t.overlap);
  return t;
}

}  // namespace interlock::contact
