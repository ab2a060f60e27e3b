#pragma once
// The paper's observables at a rest state, computed from engine-neutral data only: grain
// states, the grain shape, the container, and contact records.

#include <optional>
#include <vector>

#include "engine/engine.hpp"

namespace interlock::analysis {

/// Packing fraction, paper Sec. I: "the volume of all particles divided by the apparent volume
/// of the assembly". The apparent volume is π R_c² (z_s − z_floor), with the free-surface height
/// z_s where the horizontally averaged solid fraction φ(z) (slabs of D/10) falls to half its bulk
/// value, scanning down from the top; the bulk value is the mean of φ(z) from one diameter above
/// the floor to the median grain height. A lone grain on top raises φ(z) locally by about
/// (πD³/6)/(πR_c² D/10) ≈ 2% (R_c = 5 D), far below the half-bulk threshold, so it does not move
/// z_s (test: LoneGrainOnTopDoesNotMoveTheSurface).
struct PackingFraction {
  double eta = 0.0;            ///< total grain volume / apparent volume
  double surfaceHeight = 0.0;  ///< z_s above the floor (unit: m)
  double profileBulk = 0.0;    ///< plateau value of φ(z) used for the surface threshold
};

/// φ(z) in slabs of thickness `slab`: each child sphere's exact slab intersection (spherical
/// segments), scaled by V_union / Σ V_child so that each grain contributes its true volume.
std::vector<double> solidFractionProfile(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains,
                                         double containerRadius, double floorZ, double slab, std::size_t slabs);

PackingFraction packingFraction(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains,
                                const engine::ContainerSpec& container);

/// Bulk packing fraction in a core cylinder (radius R_c − 2D, from z_floor + 2D to z_s − 2D),
/// by point sampling of the exact union of every grain's children on a fixed Halton set.
struct BulkPackingFraction {
  double eta = 0.0;
  double standardError = 0.0;  ///< binomial sampling error sqrt(η(1−η)/M)
  long samples = 0;
};
BulkPackingFraction bulkPackingFraction(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains,
                                        const engine::ContainerSpec& container, double surfaceHeight,
                                        long samples = 200000);

/// Rotation angle of each grain between two rest states (paper eq. 6), from the relative
/// rotation q_prev⁻¹ q_now: α = 2 atan2(|v|, |w|), the same angle as
/// acos(½ Σ_{n,t,s} v_{t−1}·v_t − ½) but accurate for small angles.
double rotationAngle(const engine::Quat& before, const engine::Quat& after);
/// μr (paper eq. 5): the mean of α over the grains.
double rotationalMobility(const std::vector<engine::GrainState>& before, const std::vector<engine::GrainState>& after);

/// Normal forces of all grain-grain contacts in units of the grain weight m g.
std::vector<double> normalForcesOverWeight(const std::vector<engine::ContactRecord>& contacts, double weight);

/// Probability density of samples in bins of `width` from 0 (the last bin holds the maximum):
/// returns the bin edges (n + 1) and the density per bin (n), normalised to unit integral.
std::pair<std::vector<double>, std::vector<double>> histogram(const std::vector<double>& samples, double width);

/// λ of f(x) = λ exp(−λx) (paper eq. 7) by maximum likelihood: 1 / mean.
double exponentialRate(const std::vector<double>& samples);

/// The inverse-logarithmic compaction law, paper eq. (4), fitted to η(t) with η0 = η(0) fixed.
struct CompactionFit {
  bool converged = false;
  double etaInfinity = 0.0, etaInfinityError = 0.0;
  double tau = 0.0, tauError = 0.0;
  double eta0 = 0.0;
  std::string message;
};
CompactionFit fitCompaction(const std::vector<double>& eta);

}  // namespace interlock::analysis
