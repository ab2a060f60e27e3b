#include "runner/shape.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <ostream>
#include <sstream>

#include "geometry/grain.hpp"

namespace interlock::runner {
namespace {

// printf-style, into `out`.
void line(std::ostream& out, const char* format, ...) __attribute__((format(printf, 2, 3)));
void line(std::ostream& out, const char* format, ...) {
  char buf[256];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buf, sizeof buf, format, args);
  va_end(args);
  out << buf;
}

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

void printGrain(const geometry::GrainShape& g, bool json, std::ostream& out) {
  const double D = g.diameter;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(g.inertiaOverMass / (D * D));
  const Eigen::Vector3d moments = eig.eigenvalues();
  if (json) {
    std::ostringstream os;
    os << "{\"sphericity\": " << fmt(g.sphericity) << ", \"arm_ratio\": " << fmt(g.armRatio)
       << ", \"diameter_m\": " << fmt(D) << ", \"central_radius\": " << fmt(g.centralRadius / D)
       << ", \"small_radius\": " << fmt(g.smallRadius / D) << ", \"volume\": " << fmt(g.volume / (D * D * D))
       << ", \"area\": " << fmt(g.area / (D * D)) << ", \"feret_min\": " << fmt(g.feretMin / D)
       << ", \"feret_max\": " << fmt(g.feretMax / D) << ", \"feret_ratio\": " << fmt(g.feretMax / g.feretMin)
       << ", \"inertia_over_mD2\": [" << fmt(moments[0]) << ", " << fmt(moments[1]) << ", " << fmt(moments[2])
       << "], \"child_radii\": [";
    for (std::size_t i = 0; i < g.childRadii.size(); ++i) os << (i ? ", " : "") << fmt(g.childRadii[i] / D);
    os << "], \"child_centers\": [";
    for (std::size_t i = 0; i < g.childCenters.size(); ++i) {
      const Eigen::Vector3d c = g.childCenters[i] / D;
      os << (i ? ", " : "") << "[" << fmt(c.x()) << ", " << fmt(c.y()) << ", " << fmt(c.z()) << "]";
    }
    os << "], \"length_unit\": \"D\"}";
    out << os.str() << "\n";
    return;
  }
  line(out, "grain of the Ludewig-Vandewalle family (lengths in units of D = %g m)\n", D);
  line(out, "  sphericity phi        %.6f\n", g.sphericity);
  line(out, "  arm ratio a = d/R     %.6f\n", g.armRatio);
  line(out, "  central radius R      %.6f\n", g.centralRadius / D);
  line(out, "  small radius r = R/2  %.6f\n", g.smallRadius / D);
  line(out, "  volume                %.8f   (pi/6 = %.8f)\n", g.volume / (D * D * D), M_PI / 6);
  line(out, "  area                  %.8f\n", g.area / (D * D));
  line(out, "  Feret min, max        %.4f  %.4f   (ratio %.4f)\n", g.feretMin / D, g.feretMax / D,
              g.feretMax / g.feretMin);
  line(out, "  principal I / (m D^2) %.8f  %.8f  %.8f\n", moments[0], moments[1], moments[2]);
  line(out, "  child centres (D):\n");
  for (std::size_t i = 0; i < g.childCenters.size(); ++i) {
    const Eigen::Vector3d c = g.childCenters[i] / D;
    line(out, "    %2zu  % .6f % .6f % .6f   r = %.6f\n", i, c.x(), c.y(), c.z(), g.childRadii[i] / D);
  }
}

}  // namespace

int printShape(const ShapeOptions& options, std::ostream& out, std::ostream& err) {
  try {
    geometry::GrainShape g;
    if (options.armRatio) {
      g = geometry::makeGrainFromArmRatio(*options.armRatio, options.diameter);
    } else if (!options.sphericity.empty()) {
      std::size_t used = 0;
      double value = 0.0;
      try {
        value = std::stod(options.sphericity, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != options.sphericity.size() || used == 0) {
        err << "interlock shape: --sphericity expects a number, got '" << options.sphericity << "'\n";
        return 2;
      }
      g = geometry::makeGrainFromSphericity(value, options.diameter);
    } else {
      err << "interlock shape: give --sphericity PHI or --arm-ratio A\n";
      return 2;
    }
    printGrain(g, options.json, out);
    return 0;
  } catch (const std::invalid_argument& e) {
    err << "interlock shape: " << e.what() << "\n";
    return 2;
  }
}

}  // namespace interlock::runner
