#pragma once
// The paper's grain family (Ludewig & Vandewalle 2012, Table I): a central sphere of radius R
// and 14 spheres of radius R/2 whose centres sit at distance d = a R along the 6 directions
// ±x, ±y, ±z and the 8 cube diagonals (±1, ±1, ±1)/√3 (docs/physics.md: this arrangement reproduces
// Table I's Feret widths). The grain is scaled so that the union volume is π D³ / 6: every
// shape has the mass of a sphere of diameter D.

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "geometry/sphere_union.hpp"

namespace interlock::geometry {

/// Arm ratio a = d/R at which the small spheres touch the central one from outside and the
/// grain falls apart: the end of the family.
inline constexpr double kDetachmentArmRatio = 1.5;
/// At and below this arm ratio the small spheres lie inside the central one: a plain sphere.
inline constexpr double kSphereArmRatio = 0.5;

/// A rigid grain: a union of child spheres. The paper's family (makeGrainFromArmRatio,
/// makeGrainFromSphericity) is one source of spheres; a list of them (makeGrainFromSpheres, a
/// scene's [grain] spheres file) is the other. The family's own fields are NaN for the latter.
struct GrainShape {
  double armRatio = 0.0;        ///< a = d / R (dimensionless); NaN outside the family
  double diameter = 0.0;        ///< volume-equivalent diameter D (unit: m)
  double centralRadius = 0.0;   ///< R (unit: m); NaN outside the family
  double smallRadius = 0.0;     ///< R / 2 (unit: m); NaN outside the family
  /// Child sphere centres in the body frame, centroid at the origin (unit: m). The family: 15
  /// children, or a single one for a plain sphere (a <= 0.5).
  std::vector<Eigen::Vector3d> childCenters;
  std::vector<double> childRadii;            ///< (unit: m)
  double volume = 0.0;                       ///< union volume (unit: m³)
  double area = 0.0;                         ///< union surface (unit: m²)
  double sphericity = 1.0;                   ///< π^(1/3) (6V)^(2/3) / A (dimensionless)
  /// Inertia tensor of the union about its centroid per unit mass (unit: m²): I = m · this.
  Eigen::Matrix3d inertiaOverMass = Eigen::Matrix3d::Zero();
  double feretMin = 0.0;                     ///< (unit: m)
  double feretMax = 0.0;                     ///< (unit: m)
  double boundingRadius = 0.0;               ///< max over children of |c| + r (unit: m)
  /// Largest distance from the centroid to a child centre (unit: m): sets the smallest
  /// effective mass of an off-centre contact (contact law, time step).
  double maxChildOffset = 0.0;
};

/// The grain that is the union of `spheres` (any length unit, any number, overlapping or not, but
/// connected), moved so that its centroid is the origin: the exact union volume, centre and
/// inertia (sphere_union.hpp), sphericity, Feret widths. With `diameter` D (unit: m) it is
/// scaled to the volume-equivalent diameter D (the spheres then have any unit); without, the
/// spheres are in metres and D is their union's. Throws std::invalid_argument for an empty
/// list, a non-positive radius, a non-finite centre or a union in pieces, naming the sphere.
GrainShape makeGrainFromSpheres(const std::vector<Sphere>& spheres, std::optional<double> diameter = std::nullopt);

/// Sphericity of the (scale-free) arrangement with arm ratio a.
double sphericityOfArmRatio(double armRatio);

/// Reachable sphericities: (sphericityOfArmRatio(1.5), 1].
double minimumSphericity();

/// The grain with arm ratio a in [0, 1.5) scaled to diameter D (unit: m).
/// Throws std::invalid_argument naming the valid range otherwise.
GrainShape makeGrainFromArmRatio(double armRatio, double diameter);

/// The grain of sphericity φ, found by a bracketing root finder on a ∈ [0.5, 1.5).
/// φ = 1 gives a plain sphere. Throws std::invalid_argument naming the reachable range.
GrainShape makeGrainFromSphericity(double sphericity, double diameter);

/// The 15 unscaled spheres (R = 1) of the arrangement with arm ratio a.
std::vector<Sphere> arrangement(double armRatio);

/// Feret width of a set of spheres in the unit direction n.
double feretWidth(const std::vector<Eigen::Vector3d>& centers, const std::vector<double>& radii,
                  const Eigen::Vector3d& direction);

struct FeretExtremes {
  double minimum = 0.0;
  double maximum = 0.0;
  Eigen::Vector3d minimumDirection = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d maximumDirection = Eigen::Vector3d::UnitZ();
};

/// Global search over directions: a Fibonacci sampling of the half sphere, then a local
/// pattern search from the best samples (the width function has kinks, so no gradients).
FeretExtremes feretExtremes(const std::vector<Eigen::Vector3d>& centers, const std::vector<double>& radii,
                            int samples = 4000);

}  // namespace interlock::geometry
