// `interlock shape`: print one grain of the family, as text or JSON.
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>

#include "app_commands.hpp"
#include "geometry/grain.hpp"

namespace interlock::app {
namespace {

struct ShapeOptions {
  std::string sphericity;  // parsed by hand so "abc" gets our message, not a generic one
  std::optional<double> armRatio;
  double diameter = 0.01;
  bool json = false;
};

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

void printShape(const geometry::GrainShape& g, bool json) {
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
    std::cout << os.str() << "\n";
    return;
  }
  std::printf("grain of the Ludewig-Vandewalle family (lengths in units of D = %g m)\n", D);
  std::printf("  sphericity phi        %.6f\n", g.sphericity);
  std::printf("  arm ratio a = d/R     %.6f\n", g.armRatio);
  std::printf("  central radius R      %.6f\n", g.centralRadius / D);
  std::printf("  small radius r = R/2  %.6f\n", g.smallRadius / D);
  std::printf("  volume                %.8f   (pi/6 = %.8f)\n", g.volume / (D * D * D), M_PI / 6);
  std::printf("  area                  %.8f\n", g.area / (D * D));
  std::printf("  Feret min, max        %.4f  %.4f   (ratio %.4f)\n", g.feretMin / D, g.feretMax / D,
              g.feretMax / g.feretMin);
  std::printf("  principal I / (m D^2) %.8f  %.8f  %.8f\n", moments[0], moments[1], moments[2]);
  std::printf("  child centres (D):\n");
  for (std::size_t i = 0; i < g.childCenters.size(); ++i) {
    const Eigen::Vector3d c = g.childCenters[i] / D;
    std::printf("    %2zu  % .6f % .6f % .6f   r = %.6f\n", i, c.x(), c.y(), c.z(), g.childRadii[i] / D);
  }
}

}  // namespace

void registerShape(CLI::App& app) {
  auto options = std::make_shared<ShapeOptions>();
  CLI::App* cmd = app.add_subcommand("shape", "Print the grain of a given sphericity: arm ratio, radii, volume, "
                                              "area, Feret widths, inertia, child centres");
  auto* phi = cmd->add_option("--sphericity,-s", options->sphericity,
                              "Sphericity phi in (phi_min, 1]; phi = 1 is a plain sphere");
  auto* arm = cmd->add_option("--arm-ratio,-a", options->armRatio,
                              "Arm ratio a = d/R in [0, 1.5) instead of a sphericity");
  phi->excludes(arm);
  cmd->add_option("--diameter,-D", options->diameter, "Volume-equivalent diameter D (unit: m)")
      ->capture_default_str();
  cmd->add_flag("--json", options->json, "Print one JSON object, lengths in units of D");
  cmd->callback([options]() {
    try {
      geometry::GrainShape g;
      if (options->armRatio) {
        g = geometry::makeGrainFromArmRatio(*options->armRatio, options->diameter);
      } else if (!options->sphericity.empty()) {
        std::size_t used = 0;
        double value = 0.0;
        try {
          value = std::stod(options->sphericity, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used != options->sphericity.size() || used == 0) {
          std::cerr << "interlock shape: --sphericity expects a number, got '" << options->sphericity << "'\n";
          setExitCode(2);
          return;
        }
        g = geometry::makeGrainFromSphericity(value, options->diameter);
      } else {
        std::cerr << "interlock shape: give --sphericity PHI or --arm-ratio A\n";
        setExitCode(2);
        return;
      }
      printShape(g, options->json);
    } catch (const std::invalid_argument& e) {
      std::cerr << "interlock shape: " << e.what() << "\n";
      setExitCode(2);
    }
  });
}

}  // namespace interlock::app
