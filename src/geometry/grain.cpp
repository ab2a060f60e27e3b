#include "geometry/grain.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "geometry/sphere_union.hpp"

namespace interlock::geometry {
namespace {


double sphericityOf(double volume, double area) {
  return std::cbrt(M_PI) * std::pow(6.0 * volume, 2.0 / 3.0) / area;
}

std::vector<Eigen::Vector3d> armDirections() {
  std::vector<Eigen::Vector3d> d;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {1.0, -1.0}) {
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      v[axis] = sign;
      d.push_back(v);
    }
  }
  for (double x : {1.0, -1.0})
    for (double y : {1.0, -1.0})
      for (double z : {1.0, -1.0}) d.push_back(Eigen::Vector3d(x, y, z).normalized());
  return d;
}

std::string rangeMessage(const char* what, double value) {
  std::ostringstream os;
  os.precision(6);
  os << what << " " << value << " is outside the reachable range: sphericity must lie in ("
     << minimumSphericity() << ", 1] (arm ratio a = d/R in [0, " << kDetachmentArmRatio
     << "); at a = 1.5 the small spheres detach)";
  return os.str();
}

}  // namespace

std::vector<Sphere> arrangement(double armRatio) {
  std::vector<Sphere> spheres;
  spheres.push_back({Eigen::Vector3d::Zero(), 1.0});
  for (const Eigen::Vector3d& d : armDirections()) spheres.push_back({armRatio * d, 0.5});
  return spheres;
}

double sphericityOfArmRatio(double armRatio) {
  if (armRatio <= kSphereArmRatio) return 1.0;
  const UnionProperties p = unionProperties(arrangement(armRatio));
  return sphericityOf(p.volume, p.area);
}

double minimumSphericity() {
  static const double value = sphericityOfArmRatio(kDetachmentArmRatio);
  return value;
}

double feretWidth(const std::vector<Eigen::Vector3d>& centers, const std::vector<double>& radii,
                  const Eigen::Vector3d& direction) {
  double hi = -1e300, lo = 1e300;
  for (std::size_t i = 0; i < centers.size(); ++i) {
    const double p = centers[i].dot(direction);
    hi = std::max(hi, p + radii[i]);
    lo = std::min(lo, p - radii[i]);
  }
  return hi - lo;
}

FeretExtremes feretExtremes(const std::vector<Eigen::Vector3d>& centers, const std::vector<double>& radii,
                            int samples) {
  auto direction = [](double theta, double phi) {
    return Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
  };
  struct Candidate { double width, theta, phi; };
  std::vector<Candidate> all;
  all.reserve(static_cast<std::size_t>(samples));
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < samples; ++i) {
    const double z = 1.0 - (i + 0.5) / samples;  // upper half sphere: width(n) = width(-n)
    const double theta = std::acos(z), phi = golden * i;
    all.push_back({feretWidth(centers, radii, direction(theta, phi)), theta, phi});
  }
  // Pattern search in (θ, φ) from a sample, towards smaller (sign = +1) or larger (-1) width.
  auto refine = [&](Candidate c, double sign) {
    double step = 2.0 * std::sqrt(4.0 * M_PI / samples);
    while (step > 1e-12) {
      bool improved = false;
      for (auto [dt, dp] : {std::pair{step, 0.0}, {-step, 0.0}, {0.0, step}, {0.0, -step},
                            {step, step}, {-step, -step}, {step, -step}, {-step, step}}) {
        const double w = feretWidth(centers, radii, direction(c.theta + dt, c.phi + dp));
        if (sign * (w - c.width) < 0.0) {
          c = {w, c.theta + dt, c.phi + dp};
          improved = true;
        }
      }
      if (!improved) step *= 0.5;
    }
    return c;
  };
  FeretExtremes result;
  for (double sign : {1.0, -1.0}) {
    std::sort(all.begin(), all.end(), [&](const Candidate& a, const Candidate& b) {
      return sign * a.width < sign * b.width;
    });
    Candidate best = all.front();
    const std::size_t starts = std::min<std::size_t>(12, all.size());
    for (std::size_t k = 0; k < starts; ++k) {
      const Candidate r = refine(all[k], sign);
      if (sign * r.width < sign * best.width) best = r;
    }
    if (sign > 0) {
      result.minimum = best.width;
      result.minimumDirection = direction(best.theta, best.phi);
    } else {
      result.maximum = best.width;
      result.maximumDirection = direction(best.theta, best.phi);
    }
  }
  return result;
}

GrainShape makeGrainFromArmRatio(double armRatio, double diameter) {
  if (!(armRatio >= 0.0 && armRatio < kDetachmentArmRatio)) {
    std::ostringstream os;
    os << "arm ratio " << armRatio << " is outside [0, " << kDetachmentArmRatio
       << "): at a = 1.5 the small spheres detach from the central one";
    throw std::invalid_argument(os.str());
  }
  if (!(diameter > 0.0) || !std::isfinite(diameter)) {
    throw std::invalid_argument("grain diameter must be a positive length (unit: m)");
  }
  GrainShape g;
  g.armRatio = armRatio;
  g.diameter = diameter;
  if (armRatio <= kSphereArmRatio) {
    // The small spheres lie inside the central one: the union is that sphere.
    g.centralRadius = 0.5 * diameter;
    g.smallRadius = 0.5 * g.centralRadius;
    g.childCenters = {Eigen::Vector3d::Zero()};
    g.childRadii = {g.centralRadius};
    g.volume = M_PI * std::pow(diameter, 3) / 6.0;
    g.area = M_PI * diameter * diameter;
    g.sphericity = 1.0;
    g.inertiaOverMass = 0.4 * g.centralRadius * g.centralRadius * Eigen::Matrix3d::Identity();
    g.feretMin = g.feretMax = diameter;
    g.boundingRadius = g.centralRadius;
    g.maxChildOffset = 0.0;
    return g;
  }
  GrainShape family = makeGrainFromSpheres(arrangement(armRatio), diameter);
  family.armRatio = armRatio;
  family.centralRadius = family.childRadii.front();  // the arrangement's first sphere, scaled
  family.smallRadius = 0.5 * family.centralRadius;
  return family;
}

GrainShape makeGrainFromSpheres(const std::vector<Sphere>& spheres, std::optional<double> diameter) {
  if (spheres.empty()) throw std::invalid_argument("a grain needs at least one sphere");
  for (std::size_t i = 0; i < spheres.size(); ++i) {
    const Sphere& s = spheres[i];
    if (!s.center.allFinite() || !(s.radius > 0.0) || !std::isfinite(s.radius)) {
      std::ostringstream os;
      os << "sphere " << i + 1 << ": the centre must be finite and the radius a positive length (got radius "
         << s.radius << ")";
      throw std::invalid_argument(os.str());
    }
  }
  if (diameter && (!(*diameter > 0.0) || !std::isfinite(*diameter)))
    throw std::invalid_argument("grain diameter must be a positive length (unit: m)");
  // One rigid body: every sphere must overlap or touch another through a chain (a union in
  // pieces is, in a file, most likely a slip of units between the centres and the radii).
  std::vector<int> component(spheres.size(), -1);
  component[0] = 0;
  for (bool grew = true; grew;) {
    grew = false;
    for (std::size_t i = 0; i < spheres.size(); ++i) {
      if (component[i] < 0) continue;
      for (std::size_t j = 0; j < spheres.size(); ++j) {
        if (component[j] >= 0) continue;
        // Touching counts (to rounding: a file's decimals rarely meet exactly).
        if ((spheres[i].center - spheres[j].center).norm() <= (spheres[i].radius + spheres[j].radius) * (1.0 + 1e-9)) {
          component[j] = 0;
          grew = true;
        }
      }
    }
  }
  for (std::size_t i = 0; i < spheres.size(); ++i) {
    if (component[i] < 0) {
      std::ostringstream os;
      os << "sphere " << i + 1 << " touches none of the spheres joined to sphere 1: a grain is one connected union";
      throw std::invalid_argument(os.str());
    }
  }
  GrainShape g;
  g.armRatio = std::numeric_limits<double>::quiet_NaN();
  const UnionProperties p = unionProperties(spheres);
  // The family's arithmetic exactly (makeGrainFromArmRatio comes through here): a file that
  // holds the family's spheres gives the family's grain, bit for bit.
  const double scale = diameter ? std::cbrt(M_PI * std::pow(*diameter, 3) / 6.0 / p.volume) : 1.0;
  for (const Sphere& s : spheres) {
    g.childCenters.push_back(scale * (s.center - p.centroid));
    g.childRadii.push_back(scale * s.radius);
  }
  g.volume = p.volume * std::pow(scale, 3);
  g.diameter = diameter ? *diameter : std::cbrt(6.0 * g.volume / M_PI);
  g.area = p.area * scale * scale;
  g.sphericity = sphericityOf(p.volume, p.area);
  g.inertiaOverMass = p.inertiaPerDensity / p.volume * scale * scale;
  const FeretExtremes f = feretExtremes(g.childCenters, g.childRadii);
  g.feretMin = f.minimum;
  g.feretMax = f.maximum;
  for (std::size_t i = 0; i < g.childCenters.size(); ++i) {
    g.boundingRadius = std::max(g.boundingRadius, g.childCenters[i].norm() + g.childRadii[i]);
    g.maxChildOffset = std::max(g.maxChildOffset, g.childCenters[i].norm());
  }
  g.centralRadius = g.smallRadius = std::numeric_limits<double>::quiet_NaN();
  return g;
}

GrainShape makeGrainFromSphericity(double sphericity, double diameter) {
  if (!std::isfinite(sphericity)) throw std::invalid_argument(rangeMessage("sphericity", sphericity));
  if (sphericity == 1.0) return makeGrainFromArmRatio(0.0, diameter);
  const double phiMin = minimumSphericity();
  if (!(sphericity > phiMin && sphericity < 1.0)) throw std::invalid_argument(rangeMessage("sphericity", sphericity));
  // φ(a) falls monotonically on (0.5, 1.5): Illinois false position keeps the bracket.
  double a0 = kSphereArmRatio, f0 = 1.0 - sphericity;
  double a1 = kDetachmentArmRatio, f1 = phiMin - sphericity;
  int side = 0;
  for (int iteration = 0; iteration < 200 && a1 - a0 > 1e-13; ++iteration) {
    const double a = (a0 * f1 - a1 * f0) / (f1 - f0);
    const double f = sphericityOfArmRatio(a) - sphericity;
    if (f == 0.0) { a0 = a1 = a; break; }
    if ((f > 0.0) == (f0 > 0.0)) {
      a0 = a; f0 = f;
      if (side == -1) f1 *= 0.5;
      side = -1;
    } else {
      a1 = a; f1 = f;
      if (side == 1) f0 *= 0.5;
      side = 1;
    }
    if (std::abs(f) < 1e-13) { a0 = a1 = a; break; }
  }
  return makeGrainFromArmRatio(0.5 * (a0 + a1), diameter);
}

}  // namespace interlock::geometry
