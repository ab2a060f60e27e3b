#include "runner/plan.hpp"

#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "contact/contact_law.hpp"
#include "engine/engine.hpp"
#include "protocol/world_builder.hpp"
#include "runner/exit_codes.hpp"
#include "runner/json.hpp"
#include "scene/scene.hpp"

namespace interlock::runner {
namespace {

std::string number(double v) { return jsonNumber(v, 10); }

std::string list(const std::vector<std::string>& items) {
  std::string out = "[";
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? ", \"" : "\"") + items[i] + "\"";
  return out + "]";
}

}  // namespace

int printPlan(const RunOptions& options, bool json, std::ostream& out, std::ostream& err) {
  try {
    const scene::Scene scene = scene::loadScene(options.scenePath, runOverrides(options));
    const engine::WorldSpec world = protocol::buildWorld(scene);
    const double dt = protocol::timeStep(scene, world);
    const double mass = world.density * world.shape.volume;
    const double mMin = engine::smallestPairMass(world);
    const double tcMin = engine::criticalContactTime(world);
    const double tcCentral = contact::contactTime(0.5 * mass, world.law);
    const double gammaContinuum = contact::normalDamping(0.5 * mass, world.law);
    // The laws as the engines build them (the same mobility of one grain, engine constructors).
    const double smallestMoment =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(world.shape.inertiaOverMass * mass).eigenvalues().minCoeff();
    const contact::BodyMobility mobility = contact::bodyMobility(mass, smallestMoment, world.shape.maxChildOffset,
                                                                 world.shape.boundingRadius, world.law);
    contact::StepLaws laws(mass, mobility.normal, world.law);
    laws.prepare(dt);
    const double g = scene.gravity ? scene.gravity->acceleration : scene::kStandardGravity;
    const double omega = scene.tapping ? 2.0 * M_PI * scene.tapping->frequency : 0.0;
    const double amplitude = scene.tapping && g > 0.0 ? scene.tapping->gamma * g / (omega * omega) : 0.0;
    const long tapSteps = scene.tapping ? std::lround(2.0 * M_PI / omega / dt) : 0;
    const std::vector<std::string> effects = scene.effects();
    if (json) {
      out << "{\"scene\": \"" << scene.fileName << "\", \"engine\": \"" << scene.run.engine << "\", \"seed\": "
          << scene.run.seed << ", \"threads\": " << scene.integration.threads << ", \"grains\": " << world.grains.size()
          << ", \"sphericity\": " << number(world.shape.sphericity) << ", \"arm_ratio\": " << number(world.shape.armRatio)
          << ", \"diameter\": " << number(world.shape.diameter) << ", \"bounding_radius\": "
          << number(world.shape.boundingRadius) << ", \"children\": " << world.shape.childCenters.size()
          << ", \"mass\": " << number(mass) << ", \"smallest_effective_mass\": " << number(mMin)
          << ", \"dt\": " << number(dt) << ", \"contact_time\": " << number(tcMin)
          << ", \"contact_time_central\": " << number(tcCentral) << ", \"gamma_n_continuum\": " << number(gammaContinuum)
          << ", \"gamma_n_step\": " << number(laws.grain().damping) << ", \"k_n\": " << number(world.law.normalStiffness)
          << ", \"restitution\": " << number(world.law.restitution) << ", \"friction\": "
          << (scene.friction ? number(scene.friction->coefficient) : "null") << ", \"k_t\": "
          << (scene.friction ? number(scene.friction->tangentialDamping) : "null")
          << ", \"taps\": " << (scene.tapping ? scene.tapping->taps : 0) << ", \"tap_amplitude\": " << number(amplitude)
          << ", \"tap_steps\": " << tapSteps << ", \"effects\": " << list(effects)
          << ", \"observables\": " << list(scene.output.observables) << ", \"units\": {\"diameter\": \"m\", \"mass\": \"kg\", "
          << "\"dt\": \"s\", \"contact_time\": \"s\", \"gamma_n\": \"N s/m\", \"k_n\": \"N/m\", \"k_t\": \"N s/m\", "
          << "\"tap_amplitude\": \"m\"}}\n";
      return kExitOk;
    }
    char line[256];
    out << "plan of " << scene.fileName << " (engine " << scene.run.engine << ", seed " << scene.run.seed << ", "
        << scene.integration.threads << " thread(s)); nothing is run\n";
    auto row = [&](const char* label, double value, const char* unit) {
      std::snprintf(line, sizeof line, "  %-44s %-14.6g %s\n", label, value, unit);
      out << line;
    };
    row("grains", static_cast<double>(world.grains.size()), "");
    row("sphericity", world.shape.sphericity, "");
    row("grain mass", mass, "kg");
    row("smallest effective mass of a contact", mMin, "kg");
    row("contact time, smallest effective mass (t_c)", tcMin, "s");
    row("contact time, central grain pair", tcCentral, "s");
    row("dt", dt, "s");
    row("dt fraction t_c/dt", tcMin / dt, "");
    row("gamma_n, continuum (central pair)", gammaContinuum, "N s/m");
    row("gamma_n, for this step (central pair)", laws.grain().damping, "N s/m");
    if (scene.tapping) {
      row("tap amplitude A = Gamma g / omega^2", amplitude, "m");
      row("steps per tap period", static_cast<double>(tapSteps), "");
      row("taps", static_cast<double>(scene.tapping->taps), "");
    }
    out << "  effects: " << (effects.empty() ? "none" : "") ;
    for (std::size_t i = 0; i < effects.size(); ++i) out << (i ? ", " : "") << effects[i];
    out << "\n";
    return kExitOk;
  } catch (const std::exception& e) {
    err << "interlock plan: " << e.what() << "\n";
    return exitCodeFor(e);
  }
}

}  // namespace interlock::runner
