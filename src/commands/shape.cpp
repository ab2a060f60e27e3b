#include "commands/shape.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <ostream>
#include <sstream>

#include "geometry/grain.hpp"
#include "commands/json.hpp"
#include "scene/scene.hpp"
#include "scene/spheres_file.hpp"

namespace interlock::commands {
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

// JSON's number, or null for the family's fields of a grain from a file (NaN).
std::string fmt(double v) { return jsonNumber(v, 10); }

void printGrain(const geometry::GrainShape& g, bool json, const std::string& source, std::ostream& out) {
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
    os << "], \"length_unit\": \"D\", \"source\": " << jsonString(source) << "}";
    out << os.str() << "\n";
    return;
  }
  const bool family = !std::isnan(g.armRatio);
  if (family) {
    line(out, "grain of the Ludewig-Vandewalle family (lengths in units of D = %g m)\n", D);
  } else {
    line(out, "grain of %zu spheres from %s (lengths in units of its volume-equivalent D = %g m)\n",
         g.childCenters.size(), source.c_str(), D);
  }
  line(out, "  sphericity phi        %.6f\n", g.sphericity);
  if (family) {
    line(out, "  arm ratio a = d/R     %.6f\n", g.armRatio);
    line(out, "  central radius R      %.6f\n", g.centralRadius / D);
    line(out, "  small radius r = R/2  %.6f\n", g.smallRadius / D);
  }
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
    std::string source = "the family";
    if (!options.spheres.empty()) {
      if (options.armRatio || !options.sphericity.empty()) {
        err << "interlock shape: give --spheres FILE or the family's --sphericity / --arm-ratio, not both\n";
        return 2;
      }
      const scene::SpheresFile file = scene::readSpheresFile(options.spheres);
      std::vector<geometry::Sphere> spheres;
      for (const auto& s : file.spheres) spheres.push_back({Eigen::Vector3d(s[0], s[1], s[2]), s[3]});
      try {
        g = geometry::makeGrainFromSpheres(spheres, file.unit == "diameters" ? std::optional<double>(options.diameter)
                                                                              : std::nullopt);
      } catch (const std::invalid_argument& e) {
        err << "interlock shape: " << options.spheres << ": " << e.what() << "\n";
        return 2;
      }
      source = options.spheres;
    } else if (options.armRatio) {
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
      err << "interlock shape: give --sphericity PHI, --arm-ratio A or --spheres FILE\n";
      return 2;
    }
    printGrain(g, options.json, source, out);
    return 0;
  } catch (const scene::SceneError& e) {
    err << "interlock shape: " << e.what() << "\n";
    return 2;
  } catch (const std::invalid_argument& e) {
    err << "interlock shape: " << e.what() << "\n";
    return 2;
  }
}

}  // namespace interlock::commands
