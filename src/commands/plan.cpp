#include "commands/plan.hpp"

#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>

#include "contact/models.hpp"
#include "engine/engine.hpp"
#include "protocol/run_plan.hpp"
#include "commands/exit_codes.hpp"
#include "commands/json.hpp"
#include "scene/scene.hpp"

namespace interlock::commands {
namespace {

std::string number(double v) { return jsonNumber(v, 10); }

std::string list(const std::vector<std::string>& items) {
  std::string out = "[";
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? ", \"" : "\"") + items[i] + "\"";
  return out + "]";
}

std::string exact(double v) { return jsonNumber(v, 17); }

std::string vector3(const engine::Vec3& v) { return "[" + exact(v.x()) + ", " + exact(v.y()) + ", " + exact(v.z()) + "]"; }

// The start of the run for another code, to 17 digits (doubles round-trip exactly).
void printPlacement(const scene::Scene& scene, const protocol::RunPlan& plan, std::ostream& out) {
  const engine::WorldSpec& world = plan.world;
  const geometry::GrainShape& shape = world.shape;
  out << ", \"scene_text\": " << jsonString(scene.text);
  out << ", \"gamma_n_wall_continuum\": " << exact(plan.gammaWallContinuum);
  out << ", \"clamp_attractive\": " << (world.law.clampAttractiveNormalForce ? "true" : "false");
  out << ", \"frictional_walls\": " << (world.law.frictionalWalls ? "true" : "false");
  if (plan.protocol.tapping)
    out << ", \"tap_omega\": " << exact(plan.protocol.tapping->omega) << ", \"tap_gamma\": " << exact(plan.protocol.tapping->gamma);
  out << ", \"child_centers\": [";
  for (std::size_t c = 0; c < shape.childCenters.size(); ++c) out << (c ? ", " : "") << vector3(shape.childCenters[c]);
  out << "], \"child_radii\": [";
  for (std::size_t c = 0; c < shape.childRadii.size(); ++c) out << (c ? ", " : "") << exact(shape.childRadii[c]);
  const Eigen::Matrix3d inertia = shape.inertiaOverMass * plan.mass;
  out << "], \"inertia\": [";
  for (int r = 0; r < 3; ++r) out << (r ? ", " : "") << vector3(inertia.row(r).transpose());
  out << "], \"container\": ";
  if (world.container) {
    out << "{\"radius\": " << exact(world.container->radius) << ", \"floor_z\": " << exact(world.container->floorZ)
        << ", \"lid_z\": " << (world.container->lidZ ? exact(*world.container->lidZ) : "null") << "}";
  } else {
    out << "null";
  }
  out << ", \"placement\": {\"position\": [";
  for (std::size_t i = 0; i < world.grains.size(); ++i) out << (i ? ", " : "") << vector3(world.grains[i].position);
  out << "], \"orientation\": [";
  for (std::size_t i = 0; i < world.grains.size(); ++i) {
    const engine::Quat& q = world.grains[i].orientation;
    out << (i ? ", " : "") << "[" << exact(q.w()) << ", " << exact(q.x()) << ", " << exact(q.y()) << ", " << exact(q.z()) << "]";
  }
  out << "]}";
}

// The law's three models and the constants each reads, from the table (contact/models.hpp):
// as JSON ({"normal": {"model": "hooke", "normal_stiffness": 1e6}, ...}) or one line of text.
std::string lawModels(const contact::ContactLawSettings& law, bool json) {
  const contact::ChosenModels models = contact::chosenModels(law);
  const std::pair<const char*, const contact::ContactModel*> parts[] = {
      {"normal", models.normal}, {"damping", models.damping}, {"tangential", models.tangential}};
  std::string out;
  for (const auto& [part, model] : parts) {
    if (json) {
      out += std::string(out.empty() ? "{" : ", ") + "\"" + part + "\": ";
      if (!model) {
        out += "null";
        continue;
      }
      out += "{\"model\": \"" + std::string(model->name) + "\"";
      for (const contact::ModelConstant& c : model->constants) out += ", \"" + std::string(c.key) + "\": " + exact(law.*c.field);
      out += "}";
    } else {
      out += std::string(out.empty() ? "" : "; ") + part + " " + (model ? model->name : "none");
      if (!model || model->constants.empty()) continue;
      std::string constants;
      for (const contact::ModelConstant& c : model->constants)
        constants += (constants.empty() ? "" : ", ") + std::string(c.key) + " " + number(law.*c.field) +
                     (*c.unit ? std::string(" ") + c.unit : "");
      out += " (" + constants + ")";
    }
  }
  return json ? out + "}" : out;
}

}  // namespace

int printPlan(const RunOptions& options, bool json, bool placement, std::ostream& out, std::ostream& err) {
  try {
    const scene::Scene scene = scene::loadScene(options.scenePath, runOverrides(options));
    const std::size_t count = scene.fill ? static_cast<std::size_t>(scene.fill->count) : 0;
    const protocol::RunPlan plan = protocol::plan(scene, [&err, count](std::size_t placed, double seconds) {
      err << "interlock plan: placing the fill: " << placed << " of " << count << " grains (" << std::lround(seconds)
          << " s)\n" << std::flush;
    });
    const engine::WorldSpec& world = plan.world;
    const double dt = plan.dt, mass = plan.mass, mMin = plan.smallestEffectiveMass, tcMin = plan.contactTime;
    const double tcCentral = plan.contactTimeCentral, gammaContinuum = plan.gammaContinuum;
    const std::optional<protocol::TapSettings>& tapping = plan.protocol.tapping;
    const double amplitude = tapping ? tapping->amplitude : 0.0;
    const long tapSteps = tapping ? tapping->stepsPerTap : 0;
    const std::vector<std::string>& effects = plan.effects;
    if (json) {
      out << "{\"scene\": " << jsonString(scene.fileName) << ", \"engine\": \"" << scene.run.engine << "\", \"seed\": "
          << scene.run.seed << ", \"threads\": " << scene.integration.threads << ", \"engine_threads\": "
          << scene.integration.threads
          << ", \"grains\": " << world.grains.size()
          << ", \"sphericity\": " << number(world.shape.sphericity) << ", \"arm_ratio\": " << number(world.shape.armRatio)
          << ", \"diameter\": " << number(world.shape.diameter) << ", \"bounding_radius\": "
          << number(world.shape.boundingRadius) << ", \"children\": " << world.shape.childCenters.size()
          << ", \"mass\": " << number(mass) << ", \"smallest_effective_mass\": " << number(mMin)
          << ", \"dt\": " << number(dt) << ", \"contact_time\": " << number(tcMin)
          << ", \"contact_time_central\": " << number(tcCentral) << ", \"gamma_n_continuum\": " << number(gammaContinuum)
          << ", \"gamma_n_step\": " << number(plan.gammaStep) << ", \"k_n\": " << number(world.law.normalStiffness)
          << ", \"restitution\": " << number(world.law.restitution) << ", \"friction\": "
          << (world.law.tangential ? number(world.law.friction) : "null") << ", \"k_t\": "
          << (world.law.tangential && world.law.tangentialModel == "viscous" ? number(world.law.tangentialDamping) : "null")
          << ", \"contact_models\": " << lawModels(world.law, true)
          << ", \"step_time_scale\": " << number(engine::stepTimeScale(world))
          << ", \"taps\": " << (tapping ? tapping->taps : 0) << ", \"tap_amplitude\": " << number(amplitude)
          << ", \"tap_steps\": " << tapSteps << ", \"gravity\": " << number(plan.gravity)
          << ", \"max_overlap\": " << number(plan.protocol.maxOverlap) << ", \"relax\": {\"kinetic_energy\": "
          << number(plan.protocol.relax.kineticEnergy) << ", \"max_speed\": " << number(plan.protocol.relax.maxSpeed)
          << ", \"min_duration\": " << number(plan.protocol.relax.minDuration) << ", \"max_time\": "
          << number(plan.protocol.relax.maxTime) << "}" << ", \"effects\": " << list(effects)
          << ", \"observables\": " << list(plan.observables.names) << ", \"units\": {\"diameter\": \"m\", \"mass\": \"kg\", "
          << "\"dt\": \"s\", \"contact_time\": \"s\", \"gamma_n\": \"N s/m\", \"k_n\": \"N/m\", \"k_t\": \"N s/m\", "
          << "\"tap_amplitude\": \"m\", \"gravity\": \"m/s^2\", \"max_overlap\": \"m\", \"relax\": \"J per grain, m/s, s, s\"}";
      if (placement) printPlacement(scene, plan, out);
      out << "}\n";
      return kExitOk;
    }
    char line[256];
    out << "plan of " << scene.fileName << " (engine " << scene.run.engine << ", seed " << scene.run.seed << ", "
        << threadsNote(scene.integration.threads) << "); nothing is run\n";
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
    if (engine::stepTimeScale(world) < tcMin) row("time scale of a stiffer contact model", engine::stepTimeScale(world), "s");
    row("dt", dt, "s");
    row("dt fraction t_c/dt", tcMin / dt, "");
    row("gamma_n, continuum (central pair)", gammaContinuum, "N s/m");
    row("gamma_n, for this step (central pair)", plan.gammaStep, "N s/m");
    if (tapping) {
      row("tap amplitude A = Gamma g / omega^2", amplitude, "m");
      row("steps per tap period", static_cast<double>(tapSteps), "");
      row("taps", static_cast<double>(tapping->taps), "");
    }
    out << "  contact law: " << lawModels(world.law, false) << "\n";
    out << "  effects: " << (effects.empty() ? "none" : "") ;
    for (std::size_t i = 0; i < effects.size(); ++i) out << (i ? ", " : "") << effects[i];
    out << "\n";
    return kExitOk;
  } catch (const std::exception& e) {
    err << "interlock plan: " << e.what() << "\n";
    return exitCodeFor(e);
  }
}

}  // namespace interlock::commands
