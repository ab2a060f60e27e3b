#pragma once
// Exact mass properties of a union of (possibly overlapping) spheres.
//
// Why not sum the spheres: overlapping children would count the shared volume twice, the
// classic clump bug (docs/physics.md). Why not Monte Carlo: its noise (~1e-3 at 1e6 samples) is
// far above the 1e-5 we need for the sphericity inversion and the inertia.
//
// Method: slice the union by planes z = const. Each slice is a union of discs whose
// boundary is a set of circular arcs; Green's theorem over those arcs gives the slice's
// area and its first and second moments exactly (up to the arc quadrature, which is exact
// to rounding: the integrands are trigonometric polynomials of degree <= 4). The exposed
// surface follows from Archimedes' hat-box theorem: a sphere's zone between z and z + dz
// over azimuth dθ has area R dθ dz, so the exposed area is ∫ Σ_i R_i Θ_i(z) dz with Θ_i the
// exposed angle of circle i in the slice. The z integral is adaptive Gauss–Kronrod between
// the heights where the slice topology changes (sphere poles, extreme heights of every
// pairwise intersection circle, triple points); a smoothstep substitution removes the
// square-root behaviour at those heights, so the quadrature converges fast.

#include <Eigen/Geometry>
#include <vector>

namespace interlock::geometry {

struct Sphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< (unit: m, or any length unit)
  double radius = 0.0;                               ///< (unit: same as center)
};

struct UnionQuadrature {
  /// Target relative error of each integrated moment (dimensionless).
  double relativeTolerance = 1e-11;
  /// Maximum bisection depth of the adaptive z integral.
  int maxDepth = 40;
};

struct UnionProperties {
  double volume = 0.0;                                  ///< (unit: L^3)
  double area = 0.0;                                    ///< exposed surface (unit: L^2)
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();   ///< (unit: L)
  /// ∫ (|r|² 1 - r rᵀ) dV about the centroid: the inertia tensor per unit density (unit: L^5).
  Eigen::Matrix3d inertiaPerDensity = Eigen::Matrix3d::Zero();
  /// Number of slice evaluations the quadrature used (for the convergence study).
  long sliceEvaluations = 0;
};

/// Volume, exposed area, centroid and inertia of the union of `spheres`.
UnionProperties unionProperties(const std::vector<Sphere>& spheres,
                                const UnionQuadrature& quadrature = {});

/// Naive sum of the spheres' own volumes and inertias about the common centroid, as a
/// clump code that ignores overlaps would compute it. Only for tests and documentation:
/// it is wrong for overlapping spheres.
UnionProperties naiveSumOfSpheres(const std::vector<Sphere>& spheres);

}  // namespace interlock::geometry
