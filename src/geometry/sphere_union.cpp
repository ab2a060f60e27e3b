#include "geometry/sphere_union.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace interlock::geometry {
namespace {

constexpr double kTwoPi = 2.0 * M_PI;

// The moments integrated over z. A slice contributes its area moments, weighted by z.
enum Moment : int { kVolume, kMx, kMy, kMz, kMxx, kMyy, kMzz, kMxy, kMxz, kMyz, kArea, kMomentCount };
using Moments = std::array<double, kMomentCount>;

// 16-point Gauss–Legendre nodes and weights on [-1, 1].
constexpr std::array<double, 8> kGl16Nodes = {
    0.0950125098376374, 0.2816035507792589, 0.4580167776572274, 0.6178762444026438,
    0.7554044083550030, 0.8656312023878318, 0.9445750230732326, 0.9894009349916499};
constexpr std::array<double, 8> kGl16Weights = {
    0.1894506104550685, 0.1826034150449236, 0.1691565193950025, 0.1495959888165767,
    0.1246289712555339, 0.0951585116824928, 0.0622535239386479, 0.0271524594117541};

struct Disc {
  double cx, cy, rho, sphereRadius;
};

// Slice moments of a union of discs: area, ∫x, ∫y, ∫x², ∫y², ∫xy, and Σ R_i Θ_i.
struct SliceMoments {
  double area = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0, exposedArc = 0;
};

// Green's theorem along the arc θ ∈ [a, b] of one circle, traversed counter-clockwise.
void addArc(const Disc& d, double a, double b, SliceMoments& m) {
  // Quarter-circle pieces keep the 16-point rule exact to rounding for degree-4 trig polynomials.
  const int pieces = std::max(1, static_cast<int>(std::ceil((b - a) / (0.5 * M_PI))));
  const double h = (b - a) / pieces;
  for (int p = 0; p < pieces; ++p) {
    const double mid = a + (p + 0.5) * h;
    const double half = 0.5 * h;
    for (std::size_t k = 0; k < 16; ++k) {
      const double node = (k < 8) ? -kGl16Nodes[7 - k] : kGl16Nodes[k - 8];
      const double weight = ((k < 8) ? kGl16Weights[7 - k] : kGl16Weights[k - 8]) * half;
      const double theta = mid + half * node;
      const double c = std::cos(theta), s = std::sin(theta);
      const double x = d.cx + d.rho * c, y = d.cy + d.rho * s;
      const double dx = -d.rho * s * weight, dy = d.rho * c * weight;
      m.area += x * dy;
      m.sx += 0.5 * x * x * dy;
      m.sy += -0.5 * y * y * dx;
      m.sxx += x * x * x / 3.0 * dy;
      m.syy += -y * y * y / 3.0 * dx;
      m.sxy += 0.5 * x * x * y * dy;
    }
  }
  m.exposedArc += d.sphereRadius * (b - a);
}

SliceMoments sliceMoments(const std::vector<Sphere>& spheres, double z, std::vector<Disc>& discs,
                          std::vector<std::pair<double, double>>& covered) {
  discs.clear();
  for (const Sphere& s : spheres) {
    const double dz = z - s.center.z();
    const double rho2 = s.radius * s.radius - dz * dz;
    if (rho2 > 0.0) discs.push_back({s.center.x(), s.center.y(), std::sqrt(rho2), s.radius});
  }
  SliceMoments m;
  for (std::size_t i = 0; i < discs.size(); ++i) {
    const Disc& di = discs[i];
    covered.clear();
    bool fullyCovered = false;
    for (std::size_t j = 0; j < discs.size() && !fullyCovered; ++j) {
      if (j == i) continue;
      const Disc& dj = discs[j];
      const double ex = dj.cx - di.cx, ey = dj.cy - di.cy;
      const double dist = std::hypot(ex, ey);
      if (dist == 0.0 && di.rho == dj.rho) {
        fullyCovered = j < i;  // identical discs: the lower index owns the boundary
        continue;
      }
      if (dist + di.rho <= dj.rho) { fullyCovered = true; continue; }
      if (dist >= di.rho + dj.rho || dist + dj.rho <= di.rho) continue;
      const double centre = std::atan2(ey, ex);
      const double cosHalf = (di.rho * di.rho + dist * dist - dj.rho * dj.rho) / (2.0 * di.rho * dist);
      const double half = std::acos(std::clamp(cosHalf, -1.0, 1.0));
      double lo = centre - half, hi = centre + half;
      if (lo < 0.0) { lo += kTwoPi; hi += kTwoPi; }
      if (hi > kTwoPi) {
        covered.emplace_back(lo, kTwoPi);
        covered.emplace_back(0.0, hi - kTwoPi);
      } else {
        covered.emplace_back(lo, hi);
      }
    }
    if (fullyCovered) continue;
    std::sort(covered.begin(), covered.end());
    double cursor = 0.0;
    for (const auto& [lo, hi] : covered) {
      if (lo > cursor) addArc(di, cursor, lo, m);
      cursor = std::max(cursor, hi);
    }
    if (cursor < kTwoPi) addArc(di, cursor, kTwoPi, m);
  }
  return m;
}

// Heights at which the topology of the slice changes: the integrand is smooth between them.
std::vector<double> breakpoints(const std::vector<Sphere>& spheres) {
  std::vector<double> z;
  for (const Sphere& s : spheres) {
    z.push_back(s.center.z() - s.radius);
    z.push_back(s.center.z() + s.radius);
  }
  const std::size_t n = spheres.size();
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const Eigen::Vector3d axis = spheres[j].center - spheres[i].center;
      const double dist = axis.norm();
      const double ri = spheres[i].radius, rj = spheres[j].radius;
      if (dist <= std::abs(ri - rj) || dist >= ri + rj) continue;
      const Eigen::Vector3d u = axis / dist;
      const double t = (dist * dist + ri * ri - rj * rj) / (2.0 * dist);
      const double h = std::sqrt(std::max(0.0, ri * ri - t * t));
      const Eigen::Vector3d c = spheres[i].center + t * u;
      const double zExtent = h * std::sqrt(std::max(0.0, 1.0 - u.z() * u.z()));
      z.push_back(c.z() - zExtent);
      z.push_back(c.z() + zExtent);
      // Triple points: where the circle (i, j) crosses sphere k.
      Eigen::Vector3d e1 = u.unitOrthogonal();
      Eigen::Vector3d e2 = u.cross(e1);
      for (std::size_t k = 0; k < n; ++k) {
        if (k == i || k == j) continue;
        const Eigen::Vector3d w = c - spheres[k].center;
        const double a = 2.0 * h * w.dot(e1), b = 2.0 * h * w.dot(e2);
        const double rhs = spheres[k].radius * spheres[k].radius - w.squaredNorm() - h * h;
        const double amp = std::hypot(a, b);
        if (amp == 0.0 || std::abs(rhs) > amp) continue;
        const double phase = std::atan2(b, a), spread = std::acos(rhs / amp);
        for (double psi : {phase - spread, phase + spread}) {
          z.push_back((c + h * (std::cos(psi) * e1 + std::sin(psi) * e2)).z());
        }
      }
    }
  }
  std::sort(z.begin(), z.end());
  const double zmin = z.front(), zmax = z.back();
  const double merge = 1e-13 * std::max(1.0, zmax - zmin);
  std::vector<double> unique;
  for (double v : z) {
    v = std::clamp(v, zmin, zmax);
    if (unique.empty() || v - unique.back() > merge) unique.push_back(v);
  }
  return unique;
}

// Gauss–Kronrod 7–15 nodes and weights on [-1, 1] (positive half; node 0 is the centre).
constexpr std::array<double, 8> kKronrodNodes = {
    0.000000000000000, 0.207784955007898, 0.405845151377397, 0.586087235467691,
    0.741531185599394, 0.864864423359769, 0.949107912342759, 0.991455371120813};
constexpr std::array<double, 8> kKronrodWeights = {
    0.209482141084728, 0.204432940075298, 0.190350578064785, 0.169004726639267,
    0.140653259715525, 0.104790010322250, 0.063092092629979, 0.022935322010529};
constexpr std::array<double, 4> kGauss7Weights = {0.417959183673469, 0.381830050505119,
                                                  0.279705391489277, 0.129484966168870};

class ZIntegrator {
 public:
  ZIntegrator(const std::vector<Sphere>& spheres, const UnionQuadrature& q) : spheres_(spheres), q_(q) {}

  // Integrand in the smoothstep variable t ∈ [0, 1] of the interval [za, zb].
  Moments integrand(double za, double zb, double t) {
    const double z = za + (zb - za) * t * t * (3.0 - 2.0 * t);
    const double jacobian = (zb - za) * 6.0 * t * (1.0 - t);
    ++evaluations_;
    const SliceMoments s = sliceMoments(spheres_, z, discs_, covered_);
    Moments m{};
    m[kVolume] = s.area;
    m[kMx] = s.sx;
    m[kMy] = s.sy;
    m[kMz] = z * s.area;
    m[kMxx] = s.sxx;
    m[kMyy] = s.syy;
    m[kMzz] = z * z * s.area;
    m[kMxy] = s.sxy;
    m[kMxz] = z * s.sx;
    m[kMyz] = z * s.sy;
    m[kArea] = s.exposedArc;
    for (double& v : m) v *= jacobian;
    return m;
  }

  // One Gauss–Kronrod panel on t ∈ [t0, t1]; returns the Kronrod estimate and the G–K difference.
  std::pair<Moments, Moments> panel(double za, double zb, double t0, double t1) {
    const double mid = 0.5 * (t0 + t1), half = 0.5 * (t1 - t0);
    Moments kronrod{}, gauss{};
    for (std::size_t k = 0; k < 8; ++k) {
      for (int sign : {-1, 1}) {
        if (k == 0 && sign == 1) continue;
        const Moments f = integrand(za, zb, mid + sign * half * kKronrodNodes[k]);
        for (int c = 0; c < kMomentCount; ++c) {
          kronrod[c] += kKronrodWeights[k] * f[c] * half;
          if (k % 2 == 0) gauss[c] += kGauss7Weights[k / 2] * f[c] * half;
        }
      }
    }
    Moments diff{};
    for (int c = 0; c < kMomentCount; ++c) diff[c] = std::abs(kronrod[c] - gauss[c]);
    return {kronrod, diff};
  }

  void adapt(double za, double zb, double t0, double t1, const Moments& tolerance, int depth, Moments& sum) {
    const auto [estimate, error] = panel(za, zb, t0, t1);
    bool converged = true;
    for (int c = 0; c < kMomentCount; ++c) converged = converged && error[c] <= tolerance[c];
    if (converged || depth >= q_.maxDepth) {
      for (int c = 0; c < kMomentCount; ++c) sum[c] += estimate[c];
      return;
    }
    Moments halfTolerance;
    for (int c = 0; c < kMomentCount; ++c) halfTolerance[c] = 0.5 * tolerance[c];
    const double tm = 0.5 * (t0 + t1);
    adapt(za, zb, t0, tm, halfTolerance, depth + 1, sum);
    adapt(za, zb, tm, t1, halfTolerance, depth + 1, sum);
  }

  long evaluations() const { return evaluations_; }

 private:
  const std::vector<Sphere>& spheres_;
  UnionQuadrature q_;
  long evaluations_ = 0;
  std::vector<Disc> discs_;
  std::vector<std::pair<double, double>> covered_;
};

UnionProperties finish(const Moments& m, long evaluations) {
  UnionProperties p;
  p.volume = m[kVolume];
  p.area = m[kArea];
  p.centroid = Eigen::Vector3d(m[kMx], m[kMy], m[kMz]) / p.volume;
  Eigen::Matrix3d second;
  second << m[kMxx], m[kMxy], m[kMxz], m[kMxy], m[kMyy], m[kMyz], m[kMxz], m[kMyz], m[kMzz];
  second -= p.volume * p.centroid * p.centroid.transpose();
  p.inertiaPerDensity = second.trace() * Eigen::Matrix3d::Identity() - second;
  p.sliceEvaluations = evaluations;
  return p;
}

}  // namespace

UnionProperties unionProperties(const std::vector<Sphere>& spheres, const UnionQuadrature& quadrature) {
  if (spheres.empty()) throw std::invalid_argument("unionProperties: no spheres");
  for (const Sphere& s : spheres) {
    if (!(s.radius > 0.0) || !s.center.allFinite())
      throw std::invalid_argument("unionProperties: every sphere needs a finite centre and a positive radius");
  }
  const std::vector<double> z = breakpoints(spheres);
  ZIntegrator integrator(spheres, quadrature);

  // Tolerances per moment: relative to a scale of that moment's order (volume × length^p),
  // so that moments that vanish by symmetry do not demand an impossible relative accuracy.
  double rmax = 0.0, bulk = 0.0;
  for (const Sphere& s : spheres) {
    rmax = std::max(rmax, s.center.norm() + s.radius);
    bulk = std::max(bulk, s.radius);
  }
  const double length = rmax;
  const double volumeScale = 4.0 / 3.0 * M_PI * bulk * bulk * bulk;
  Moments tolerance;
  const int order[kMomentCount] = {0, 1, 1, 1, 2, 2, 2, 2, 2, 2, -1};
  for (int c = 0; c < kMomentCount; ++c) {
    tolerance[c] = order[c] < 0 ? quadrature.relativeTolerance * 4.0 * M_PI * bulk * bulk
                                : quadrature.relativeTolerance * volumeScale * std::pow(length, order[c]);
  }
  const double totalHeight = z.back() - z.front();
  Moments sum{};
  for (std::size_t i = 0; i + 1 < z.size(); ++i) {
    const double share = (z[i + 1] - z[i]) / totalHeight;
    Moments local;
    for (int c = 0; c < kMomentCount; ++c) local[c] = tolerance[c] * std::max(share, 1e-3);
    integrator.adapt(z[i], z[i + 1], 0.0, 1.0, local, 0, sum);
  }
  return finish(sum, integrator.evaluations());
}

UnionProperties naiveSumOfSpheres(const std::vector<Sphere>& spheres) {
  UnionProperties p;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (const Sphere& s : spheres) {
    const double v = 4.0 / 3.0 * M_PI * std::pow(s.radius, 3);
    p.volume += v;
    p.area += 4.0 * M_PI * s.radius * s.radius;
    moment += v * s.center;
  }
  p.centroid = moment / p.volume;
  for (const Sphere& s : spheres) {
    const double v = 4.0 / 3.0 * M_PI * std::pow(s.radius, 3);
    const Eigen::Vector3d r = s.center - p.centroid;
    p.inertiaPerDensity += 0.4 * v * s.radius * s.radius * Eigen::Matrix3d::Identity() +
                           v * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
  }
  return p;
}

}  // namespace interlock::geometry
