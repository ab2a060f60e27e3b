#include "analysis/observables.hpp"

#include <unsupported/Eigen/NonLinearOptimization>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace interlock::analysis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Volume of a sphere (centre height zc, radius r) between the planes za < zb.
double sphereSlabVolume(double zc, double r, double za, double zb) {
  const double lo = std::max(za, zc - r) - zc, hi = std::min(zb, zc + r) - zc;
  if (hi <= lo) return 0.0;
  return M_PI * (r * r * (hi - lo) - (hi * hi * hi - lo * lo * lo) / 3.0);
}

double radicalInverse(long i, int base) {
  double f = 1.0, r = 0.0;
  while (i > 0) {
    f /= base;
    r += f * static_cast<double>(i % base);
    i /= base;
  }
  return r;
}

}  // namespace

std::vector<double> solidFractionProfile(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains,
                                         double containerRadius, double floorZ, double slab, std::size_t slabs) {
  double childVolume = 0.0;
  for (double r : shape.childRadii) childVolume += 4.0 / 3.0 * M_PI * r * r * r;
  const double correction = shape.volume / childVolume;
  std::vector<double> profile(slabs, 0.0);
  const double slabVolume = M_PI * containerRadius * containerRadius * slab;
  for (const engine::GrainState& g : grains) {
    const Eigen::Matrix3d rot = g.orientation.toRotationMatrix();
    for (std::size_t c = 0; c < shape.childCenters.size(); ++c) {
      const double zc = (g.position + rot * shape.childCenters[c]).z(), r = shape.childRadii[c];
      const long first = std::max(0L, static_cast<long>(std::floor((zc - r - floorZ) / slab)));
      const long last = std::min(static_cast<long>(slabs) - 1, static_cast<long>(std::floor((zc + r - floorZ) / slab)));
      for (long s = first; s <= last; ++s) {
        const double za = floorZ + static_cast<double>(s) * slab;
        profile[static_cast<std::size_t>(s)] += correction * sphereSlabVolume(zc, r, za, za + slab) / slabVolume;
      }
    }
  }
  return profile;
}

PackingFraction packingFraction(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains,
                                const engine::ContainerSpec& container) {
  PackingFraction p;
  if (grains.empty()) return p;
  double top = container.floorZ;
  for (const auto& g : grains) top = std::max(top, g.position.z() + shape.boundingRadius);
  const double slab = shape.diameter / 10.0;
  const std::size_t slabs = static_cast<std::size_t>(std::ceil((top - container.floorZ) / slab)) + 1;
  const std::vector<double> profile = solidFractionProfile(shape, grains, container.radius, container.floorZ, slab, slabs);
  // Plateau: the mean of φ(z) from one diameter above the floor up to the median grain height;
  // both ends are set by the bulk of the pile, not by its top, so a lone grain on top cannot
  // change them (beyond a half-rank shift of the median).
  std::vector<double> heights;
  heights.reserve(grains.size());
  for (const auto& g : grains) heights.push_back(g.position.z() - container.floorZ);
  std::nth_element(heights.begin(), heights.begin() + static_cast<long>(heights.size() / 2), heights.end());
  const double median = heights[heights.size() / 2];
  const std::size_t lo = std::min(slabs - 1, static_cast<std::size_t>(shape.diameter / slab));
  const std::size_t hi = std::min(slabs, std::max(lo + 1, static_cast<std::size_t>(median / slab)));
  p.profileBulk = std::accumulate(profile.begin() + static_cast<long>(lo), profile.begin() + static_cast<long>(hi), 0.0) /
                  static_cast<double>(hi - lo);
  const double half = 0.5 * p.profileBulk;
  double surface = top - container.floorZ;
  for (std::size_t s = slabs - 1; s > 0; --s) {
    if (profile[s - 1] >= half && profile[s] < half) {
      // Linear interpolation between slab centres.
      const double z0 = (static_cast<double>(s) - 0.5) * slab;
      surface = z0 + slab * (profile[s - 1] - half) / (profile[s - 1] - profile[s]);
      break;
    }
  }
  p.surfaceHeight = surface;
  p.eta = static_cast<double>(grains.size()) * shape.volume / (M_PI * container.radius * container.radius * surface);
  return p;
}

BulkPackingFraction bulkPackingFraction(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains,
                                        const engine::ContainerSpec& container, double surfaceHeight, long samples) {
  BulkPackingFraction b;
  const double margin = 2.0 * shape.diameter;
  const double radius = container.radius - margin;
  const double z0 = container.floorZ + margin, z1 = container.floorZ + surfaceHeight - margin;
  if (radius <= 0.0 || z1 <= z0 || samples <= 0) {
    b.eta = kNaN;
    b.standardError = kNaN;
    return b;
  }
  // Children on a uniform grid of cell h over the core's bounding box.
  double rmax = 0.0;
  for (double r : shape.childRadii) rmax = std::max(rmax, r);
  const double h = 2.0 * rmax;
  const Eigen::Vector3d lo(-radius, -radius, z0), hi(radius, radius, z1);
  const Eigen::Array3i dims = (((hi - lo) / h).array().ceil().cast<int>() + 1).max(1);
  std::vector<std::vector<std::pair<Eigen::Vector3d, double>>> cells(static_cast<std::size_t>(dims.prod()));
  auto cellIndex = [&](const Eigen::Array3i& c) { return static_cast<std::size_t>((c.z() * dims.y() + c.y()) * dims.x() + c.x()); };
  for (const auto& g : grains) {
    const Eigen::Matrix3d rot = g.orientation.toRotationMatrix();
    for (std::size_t c = 0; c < shape.childCenters.size(); ++c) {
      const Eigen::Vector3d p = g.position + rot * shape.childCenters[c];
      const double r = shape.childRadii[c];
      const Eigen::Array3i a = (((p.array() - r - lo.array()) / h).floor().cast<int>()).max(0).min(dims - 1);
      const Eigen::Array3i z = (((p.array() + r - lo.array()) / h).floor().cast<int>()).max(0).min(dims - 1);
      if (((p.array() + r) < lo.array()).any() || ((p.array() - r) > hi.array()).any()) continue;
      for (int i = a.x(); i <= z.x(); ++i)
        for (int j = a.y(); j <= z.y(); ++j)
          for (int k = a.z(); k <= z.z(); ++k) cells[cellIndex({i, j, k})].emplace_back(p, r);
    }
  }
  long inside = 0;
  for (long i = 1; i <= samples; ++i) {
    const double r = radius * std::sqrt(radicalInverse(i, 2)), theta = 2.0 * M_PI * radicalInverse(i, 3);
    const Eigen::Vector3d p(r * std::cos(theta), r * std::sin(theta), z0 + (z1 - z0) * radicalInverse(i, 5));
    const Eigen::Array3i c = (((p - lo).array() / h).floor().cast<int>()).max(0).min(dims - 1);
    for (const auto& [centre, rr] : cells[cellIndex(c)]) {
      if ((p - centre).squaredNorm() < rr * rr) {
        ++inside;
        break;
      }
    }
  }
  b.samples = samples;
  b.eta = static_cast<double>(inside) / static_cast<double>(samples);
  b.standardError = std::sqrt(b.eta * (1.0 - b.eta) / static_cast<double>(samples));
  return b;
}

double rotationAngle(const engine::Quat& before, const engine::Quat& after) {
  const engine::Quat d = before.conjugate() * after;
  return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w()));
}

double rotationalMobility(const std::vector<engine::GrainState>& before, const std::vector<engine::GrainState>& after) {
  if (before.empty() || before.size() != after.size()) return kNaN;
  double sum = 0.0;
  for (std::size_t i = 0; i < before.size(); ++i) sum += rotationAngle(before[i].orientation, after[i].orientation);
  return sum / static_cast<double>(before.size());
}

std::vector<double> normalForcesOverWeight(const std::vector<engine::ContactRecord>& contacts, double weight) {
  std::vector<double> out;
  for (const auto& c : contacts)
    if (c.grainB >= 0) out.push_back(c.normalForce / weight);
  return out;
}

std::pair<std::vector<double>, std::vector<double>> histogram(const std::vector<double>& samples, double width) {
  std::vector<double> edges{0.0}, density;
  if (samples.empty() || !(width > 0.0)) return {edges, density};
  const double top = *std::max_element(samples.begin(), samples.end());
  const std::size_t bins = std::max<std::size_t>(1, static_cast<std::size_t>(std::floor(std::max(top, 0.0) / width)) + 1);
  density.assign(bins, 0.0);
  for (std::size_t b = 0; b < bins; ++b) edges.push_back(static_cast<double>(b + 1) * width);
  for (double x : samples) {
    if (x < 0.0) continue;  // attractive tails of the dashpot, rare at rest: not part of the PDF
    density[std::min(bins - 1, static_cast<std::size_t>(x / width))] += 1.0;
  }
  for (double& d : density) d /= static_cast<double>(samples.size()) * width;
  return {edges, density};
}

double exponentialRate(const std::vector<double>& samples) {
  if (samples.empty()) return kNaN;
  const double mean = std::accumulate(samples.begin(), samples.end(), 0.0) / static_cast<double>(samples.size());
  return mean > 0.0 ? 1.0 / mean : kNaN;
}

namespace {
// Residuals of eq. (4) in (η∞, τ) for Eigen's Levenberg–Marquardt.
struct CompactionResiduals {
  using Scalar = double;
  using InputType = Eigen::VectorXd;
  using ValueType = Eigen::VectorXd;
  using JacobianType = Eigen::MatrixXd;
  const std::vector<double>& eta;
  double eta0;
  int inputs() const { return 2; }
  int values() const { return static_cast<int>(eta.size()); }
  int operator()(const Eigen::VectorXd& x, Eigen::VectorXd& f) const {
    for (int t = 0; t < values(); ++t) {
      const double l = std::log(1.0 + t / x[1]);
      f[t] = x[0] - (x[0] - eta0) / (1.0 + l) - eta[static_cast<std::size_t>(t)];
    }
    return 0;
  }
  int df(const Eigen::VectorXd& x, Eigen::MatrixXd& j) const {
    for (int t = 0; t < values(); ++t) {
      const double l = std::log(1.0 + t / x[1]);
      j(t, 0) = 1.0 - 1.0 / (1.0 + l);
      j(t, 1) = -(x[0] - eta0) * t / ((1.0 + l) * (1.0 + l) * x[1] * (x[1] + t));
    }
    return 0;
  }
};
}  // namespace

CompactionFit fitCompaction(const std::vector<double>& eta) {
  CompactionFit fit;
  if (eta.size() < 4) {
    fit.message = "too few rest states to fit eq. (4) (need 4, have " + std::to_string(eta.size()) + ")";
    return fit;
  }
  fit.eta0 = eta.front();
  CompactionResiduals residuals{eta, fit.eta0};
  Eigen::VectorXd x(2);
  x << eta.back() + 0.3 * (eta.back() - fit.eta0), 5.0;
  Eigen::LevenbergMarquardt<CompactionResiduals> lm(residuals);
  const auto status = lm.minimize(x);
  const bool ok = status == Eigen::LevenbergMarquardtSpace::RelativeReductionTooSmall ||
                  status == Eigen::LevenbergMarquardtSpace::RelativeErrorTooSmall ||
                  status == Eigen::LevenbergMarquardtSpace::RelativeErrorAndReductionTooSmall ||
                  status == Eigen::LevenbergMarquardtSpace::CosinusTooSmall;
  fit.etaInfinity = x[0];
  fit.tau = x[1];
  if (!ok || !(x[1] > 0.0) || !x.allFinite()) {
    fit.message = "the fit of eq. (4) did not converge (Levenberg-Marquardt status " + std::to_string(static_cast<int>(status)) + ")";
    return fit;
  }
  Eigen::VectorXd f(residuals.values());
  residuals(x, f);
  Eigen::MatrixXd j(residuals.values(), 2);
  residuals.df(x, j);
  const double dof = std::max(1, residuals.values() - 2);
  const Eigen::Matrix2d covariance = (j.transpose() * j).inverse() * (f.squaredNorm() / dof);
  fit.etaInfinityError = std::sqrt(covariance(0, 0));
  fit.tauError = std::sqrt(covariance(1, 1));
  fit.converged = std::isfinite(fit.etaInfinityError) && std::isfinite(fit.tauError);
  if (!fit.converged) fit.message = "the fit converged but its covariance is singular";
  return fit;
}

}  // namespace interlock::analysis
