#include "commands/export_lammps.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <system_error>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include "commands/exit_codes.hpp"
#include "commands/run_checks.hpp"
#include "contact/contact_law.hpp"
#include "contact/models.hpp"
#include "protocol/run_plan.hpp"
#include "scene/scene.hpp"

#include <toml.hpp>

namespace interlock::commands {
namespace {

namespace fs = std::filesystem;

// Doubles to 17 digits: the deck's constants and the placement round-trip exactly.
std::string exact(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

[[noreturn]] void unsupported(const std::string& what) {
  throw scene::SceneError("export lammps: " + what);
}

// The law in LAMMPS's terms. gran/hooke and wall/gran hooke multiply their dashpots by the pair's
// effective mass (the rigid bodies' masses: m/2 for two grains, m for a grain on a wall), so each
// coefficient is interlock's divided by that mass; the continuum γ_n (LAMMPS steps its own
// explicit dashpot), eq. (3)'s k_t or the spring's γ_t, and k_s for the spring.
struct LammpsLaw {
  std::string pairStyle;  // gran/hooke or gran/hooke/history
  std::string wallStyle;  // hooke or hooke/history
  double kn = 0.0, kt = 0.0, gammaNPair = 0.0, gammaTPair = 0.0, gammaNWall = 0.0, gammaTWall = 0.0, mu = 0.0;
  double muWall = 0.0;
};

LammpsLaw lammpsLaw(const contact::ContactLawSettings& law, double mass) {
  if (law.clampAttractiveNormalForce)
    unsupported("[contact] clamp_attractive = true has no counterpart in LAMMPS's gran/hooke (its normal force may turn attractive)");
  // LAMMPS's dashpots are explicit whatever [contact] implicit_dashpots says (docs/lammps.md).
  LammpsLaw out;
  const contact::ChosenModels models = contact::chosenModels(law);
  out.kn = law.normalStiffness;
  const bool dashpot = models.damping->historySize > 0;
  out.gammaNPair = dashpot ? contact::normalDamping(0.5 * mass, law) / (0.5 * mass) : 0.0;
  out.gammaNWall = dashpot ? contact::normalDamping(mass, law) / mass : 0.0;
  const bool spring = models.tangential && law.tangentialModel == "spring";
  out.pairStyle = spring ? "gran/hooke/history" : "gran/hooke";
  out.wallStyle = spring ? "hooke/history" : "hooke";
  if (models.tangential) {
    const double gammaT = spring ? law.springDamping : law.tangentialDamping;
    out.kt = spring ? law.springStiffness : 0.0;
    out.mu = law.friction;
    out.gammaTPair = gammaT / (0.5 * mass);
    if (law.frictionalWalls) {
      out.gammaTWall = gammaT / mass;
      out.muWall = law.friction;
    }
  }
  return out;
}

// LAMMPS's step study (validation/lammps_step.py writes it): the fraction n of dt = t_c/n it
// chose and one line of evidence per halving it compared.
struct StepStudy {
  double fraction = 0.0;
  std::vector<std::string> evidence;
};

StepStudy readStepStudy(const std::string& path) {
  using Value = toml::basic_value<toml::discard_comments, std::map, std::vector>;
  Value data;
  try {
    data = toml::parse<toml::discard_comments, std::map, std::vector>(path);
  } catch (const std::exception& e) {
    throw scene::SceneError("--step-study " + path + ": " + e.what());
  }
  StepStudy s;
  auto where = [&](const char* key) { return "--step-study " + path + ": key '" + key + "'"; };
  if (!data.contains("fraction") || !(data.at("fraction").is_integer() || data.at("fraction").is_floating()))
    throw scene::SceneError(where("fraction") + " must be a number n (dt = t_c/n)");
  const Value& f = data.at("fraction");
  s.fraction = f.is_integer() ? static_cast<double>(f.as_integer()) : f.as_floating();
  if (!(s.fraction >= 1.0) || !std::isfinite(s.fraction))
    throw scene::SceneError(where("fraction") + " must be at least 1, got " + exact(s.fraction));
  if (data.contains("evidence")) {
    if (!data.at("evidence").is_array()) throw scene::SceneError(where("evidence") + " must be an array of strings");
    for (const Value& line : data.at("evidence").as_array()) {
      if (!line.is_string()) throw scene::SceneError(where("evidence") + " must be an array of strings");
      s.evidence.push_back(line.as_string());
    }
  }
  return s;
}

void writeFile(const fs::path& path, const std::string& text) {
  std::ofstream file(path);
  file << text;
  file.close();
  if (!file) throw std::system_error(errno, std::generic_category(), "cannot write " + path.string());
}

}  // namespace

std::vector<TapPhase> lammpsTapPhases(double amplitude, double omega, long stepsPerTap, double dt) {
  if (stepsPerTap < 3) throw std::invalid_argument("export lammps: a tap needs at least 3 steps");
  const double jump = amplitude * omega;
  return {{1, jump / dt}, {stepsPerTap - 2, 0.0}, {1, -jump / dt}};
}

int exportLammps(const RunOptions& options, const std::string& directory, std::ostream& out, std::ostream& err,
                 const std::string& stepStudy) {
  try {
    std::vector<std::string> overrides = runOverrides(options);
    std::optional<StepStudy> study;
    if (!stepStudy.empty()) {
      for (const std::string& o : overrides)
        if (o.rfind("integration.dt_fraction=", 0) == 0 || o.rfind("integration.dt=", 0) == 0)
          throw scene::SceneError("--step-study " + stepStudy + " sets the step; --set " + o + " sets it too: give one");
      study = readStepStudy(stepStudy);
      overrides.push_back("integration.dt_fraction=" + exact(study->fraction));
    }
    const scene::Scene scene = scene::loadScene(options.scenePath, overrides);
    protocol::RunPlan plan = protocol::plan(scene);
    // --from: the stored packing's rest state instead of the fill's placement (run_checks.hpp);
    // it is then rest state 0 as it is (or, with --keep-velocities, relaxed from its motion), and
    // the deck starts with the taps.
    const std::string startedFrom = options.from.empty() ? "" : startingPoint(options.from, plan, options.keepVelocities);
    const engine::WorldSpec& world = plan.world;
    if (!world.container) unsupported(scene.fileName + ": the deck needs a [container] (its floor and cylinder)");
    if (!plan.protocol.fill) unsupported(scene.fileName + ": the deck runs the protocol: the scene needs a [fill]");
    if (scene.fill->batchHeight > 0.0) unsupported(scene.fileName + ": [fill] batch_height > 0 (a poured fill) is not exported");
    const double mass = plan.mass;
    const LammpsLaw law = lammpsLaw(world.law, mass);
    const geometry::GrainShape& shape = world.shape;
    const engine::ContainerSpec& container = *world.container;

    // Gravity acts on the child spheres (fix gravity), so their masses must sum to the grain's and
    // their mass centre be the union's centroid (no torque): child masses in proportion to their
    // volumes do both for a clump symmetric about its centroid (every grain of the family).
    std::vector<double> childMass;
    double volumes = 0.0;
    for (double r : shape.childRadii) volumes += 4.0 / 3.0 * M_PI * r * r * r;
    Eigen::Vector3d moment = Eigen::Vector3d::Zero();
    for (std::size_t c = 0; c < shape.childRadii.size(); ++c) {
      const double r = shape.childRadii[c];
      childMass.push_back(mass * 4.0 / 3.0 * M_PI * r * r * r / volumes);
      moment += childMass.back() * shape.childCenters[c];
    }
    if (moment.norm() > 1e-9 * mass * shape.diameter)
      unsupported("the grain's child spheres, weighted by volume, are not centred on the union's centroid (off by " +
                  exact(moment.norm() / mass) + " m): gravity on them would turn it; the deck needs a symmetric clump");

    fs::create_directories(directory);
    const fs::path dir(directory);
    const std::size_t n = world.grains.size(), k = shape.childCenters.size();

    // The fill's initial placement: every child sphere an atom of its grain's molecule.
    double top = container.floorZ;
    for (const auto& g : world.grains) top = std::max(top, g.position.z() + shape.boundingRadius);
    {
      std::ostringstream data;
      data << "interlock export of " << scene.fileName << " (seed " << scene.run.seed << "): "
           << (startedFrom.empty() ? "the fill's initial placement" : "the packing " + startedFrom) << "\n\n"
           << n * k << " atoms\n1 atom types\n\n";
      const double margin = 0.01 * container.radius + shape.boundingRadius;
      data << exact(-container.radius - margin) << " " << exact(container.radius + margin) << " xlo xhi\n"
           << exact(-container.radius - margin) << " " << exact(container.radius + margin) << " ylo yhi\n"
           << exact(container.floorZ - margin) << " " << exact(container.lidZ.value_or(top) + margin) << " zlo zhi\n\n"
           << "Atoms # hybrid sphere molecular\n\n";
      std::size_t id = 1;
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Matrix3d rotation = world.grains[i].orientation.normalized().toRotationMatrix();
        for (std::size_t c = 0; c < k; ++c, ++id) {
          const Eigen::Vector3d p = world.grains[i].position + rotation * shape.childCenters[c];
          const double r = shape.childRadii[c];
          const double density = childMass[c] / (4.0 / 3.0 * M_PI * r * r * r);
          data << id << " 1 " << exact(p.x()) << " " << exact(p.y()) << " " << exact(p.z()) << " " << exact(2.0 * r) << " "
               << exact(density) << " " << i + 1 << "\n";
        }
      }
      writeFile(dir / "grains.data", data.str());
    }
    // Each grain's exact union mass, centre and inertia (space frame), LAMMPS would otherwise sum
    // the spheres' own (overlaps counted twice); and its velocity and angular momentum I ω (space
    // frame), zero but for a stored state in motion (--keep-velocities).
    {
      std::ostringstream bodies;
      bodies << "# per body: id mass xcm ycm zcm ixx iyy izz ixy ixz iyz vxcm vycm vzcm lx ly lz ixcm iycm izcm\n" << n << "\n";
      const Eigen::Matrix3d inertiaBody = shape.inertiaOverMass * mass;
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Matrix3d rotation = world.grains[i].orientation.normalized().toRotationMatrix();
        const Eigen::Matrix3d I = rotation * inertiaBody * rotation.transpose();
        const Eigen::Vector3d& x = world.grains[i].position;
        bodies << i + 1 << " " << exact(mass) << " " << exact(x.x()) << " " << exact(x.y()) << " " << exact(x.z()) << " "
               << exact(I(0, 0)) << " " << exact(I(1, 1)) << " " << exact(I(2, 2)) << " " << exact(I(0, 1)) << " "
               << exact(I(0, 2)) << " " << exact(I(1, 2));
        const Eigen::Vector3d& v = world.grains[i].velocity;
        const Eigen::Vector3d L = I * world.grains[i].angularVelocity;
        for (double c : {v.x(), v.y(), v.z(), L.x(), L.y(), L.z()}) bodies << " " << exact(c);
        bodies << " 0 0 0\n";  // image flags
      }
      writeFile(dir / "bodies.txt", bodies.str());
    }

    const scene::RelaxSection& relax = plan.protocol.relax;
    const double dt = plan.dt;
    const long minSteps = std::max(1L, std::lround(relax.minDuration / dt));
    const long check = std::max(1L, std::min(10L, minSteps / 10));  // how often the rest test is evaluated (steps)
    // The relaxation: a pile is at rest when, for min_duration, the kinetic energy per grain is
    // below kinetic_energy and no material point is faster than max_speed ([relax]); max_time ends it.
    {
      std::ostringstream r;
      r << "# The relaxation to the scene's rest criterion ([relax]), included after the fill and after each tap.\n"
        << "# At rest: for min_duration = " << exact(relax.minDuration) << " s (" << minSteps << " steps), the kinetic\n"
        << "# energy per grain (translation + rotation) below " << exact(relax.kineticEnergy) << " J and no material point\n"
        << "# faster than " << exact(relax.maxSpeed) << " m/s (each child sphere's |v| + |omega| r: interlock bounds it by\n"
        << "# |v_cm| + |omega| r_bound, a little more strictly); tested every " << check << " steps. max_time = "
        << exact(relax.maxTime) << " s\n# ends a relaxation that does not reach rest (at_rest = 0 in rest.txt).\n"
        << "variable relax_start equal $(time)\n"
        << "variable reached equal 0\n"
        << "label relax_wait\n"
        << "  variable left equal $(round((v_relax_start+" << exact(relax.maxTime) << "-time)/dt))\n"
        << "  if \"${left} <= 0\" then \"jump SELF relax_end\"\n"
        << "  fix rest_begins all halt " << check << " v_at_rest == 1 error continue\n"
        << "  run ${left}\n"
        << "  unfix rest_begins\n"
        << "  if \"${at_rest} == 0\" then \"jump SELF relax_end\"\n"
        << "  variable held_from equal $(step)\n"
        << "  fix rest_ends all halt " << check << " v_at_rest == 0 error continue\n"
        << "  run " << minSteps << "\n"
        << "  unfix rest_ends\n"
        << "  if \"$(step-v_held_from) >= " << minSteps << "\" then \"variable reached equal 1\" \"jump SELF relax_end\"\n"
        << "  jump SELF relax_wait\n"
        << "label relax_end\n"
        << "include rest_state.lmp\n";
      writeFile(dir / "relax.lmp", r.str());
      // What each rest state records: one line of rest.txt, every child sphere, every contact.
      std::ostringstream state;
      state << "# One rest state recorded (included by relax.lmp, and for a stored packing's rest state 0).\n"
            << "print \"${rest_index} $(time) $(time-v_relax_start) ${reached} $(v_ke_per_grain) $(v_max_speed) $(step)\" append rest.txt screen no\n"
            << "write_dump all custom rest/children.${rest_index} id mol x y z radius modify sort id format float %.17g\n"
            << "# Every grain-grain contact (two child spheres of two grains closer than the sum of their\n"
            << "# radii: the same neighbour list and cutoff for both computes, so their rows match), for Z and C.\n"
            << "compute contact_pairs all property/local patom1 patom2 cutoff radius\n"
            << "compute contact_gap all pair/local dist cutoff radius\n"
            << "dump contacts all local 1 rest/contacts.${rest_index} index c_contact_pairs[1] c_contact_pairs[2] c_contact_gap\n"
            << "run 0\nundump contacts\nuncompute contact_gap\nuncompute contact_pairs\n";
      writeFile(dir / "rest_state.lmp", state.str());
    }

    const std::optional<protocol::TapSettings>& tap = plan.protocol.tapping;
    const double g = plan.gravity;
    std::ostringstream d;
    d << "# interlock export lammps of " << scene.fileName << ", seed " << scene.run.seed
      << " (" << options.version << "): the scene's protocol in LAMMPS.\n"
      << "# " << n << " grains of " << k << " child spheres each, sphericity " << exact(shape.sphericity)
      << "; docs/lammps.md says what is the same as interlock and what is not.\n"
      << "#\n# The time step: dt = " << exact(dt) << " s = t_c / " << exact(plan.contactTime / dt)
      << " (t_c = " << exact(plan.contactTime) << " s, the contact time of the smallest effective mass).\n"
      << (study ? "# The step of LAMMPS's own convergence study (" + stepStudy + "): the largest at which halving it\n"
                  "# no longer moves the relaxation time per tap, Z and C. Its evidence:\n"
                : "# The scene's own step; LAMMPS's dashpots are explicit, so check that the relaxation time per tap, Z and C\n"
                  "# do not change when it is halved (README.md: --set integration.dt_fraction=...).\n");
    if (study)
      for (const std::string& line : study->evidence) d << "#   " << line << "\n";
    d
      << "#\n# The tap z = A sin(w t) for one period is run in the container's frame: the walls stay still, gravity\n"
      << "# becomes g - A w^2 sin(w t), and the container's start and stop (its velocity jumps from 0 to A w and back)\n"
      << "# become the grains' velocity jumps -A w and +A w, each an impulse over one step.\n\n"
      << "units si\natom_style hybrid sphere molecular\nboundary f f m\nnewton off\ncomm_modify vel yes\n"
      << "read_data grains.data\n"
      << "neighbor " << exact(world.verletSkin * *std::min_element(shape.childRadii.begin(), shape.childRadii.end()))
      << " bin\nneigh_modify delay 0 exclude molecule/intra all\n"
      << "# The law (eqs. 1-3) per unit effective mass: k_n " << exact(law.kn) << " N/m; gamma_n/m_eff and k_t/m_eff (1/s).\n"
      << "pair_style " << law.pairStyle << " " << exact(law.kn) << " " << exact(law.kt) << " " << exact(law.gammaNPair) << " "
      << exact(law.gammaTPair) << " " << exact(law.mu) << " 1\npair_coeff * *\n"
      << "timestep " << exact(dt) << "\n"
      << "# Every fix that adds a force comes before fix rigid/small: at the setup of each `run` a body sums\n"
      << "# the forces of the fixes defined before it, and would miss the others for that run's first\n"
      << "# half-step (half of each tap's one-step impulses: measured, tests/export_test.cpp).\n"
      << "variable gravity equal " << exact(g) << "\n"
      << "fix gravity all gravity v_gravity vector 0 0 -1\n";
    const std::string wallLaw = law.wallStyle + " " + exact(law.kn) + " " + exact(law.kt) + " " + exact(law.gammaNWall) + " " +
                                exact(law.gammaTWall) + " " + exact(law.muWall) + " 1";
    d << "fix floor all wall/gran " << wallLaw << " zplane " << exact(container.floorZ) << " NULL\n"
      << "fix cylinder all wall/gran " << wallLaw << " zcylinder " << exact(container.radius) << "\n";
    if (container.lidZ) d << "fix lid all wall/gran " << wallLaw << " zplane NULL " << exact(*container.lidZ) << "\n";
    d << "fix rigid all rigid/small molecule infile bodies.txt reinit no\n";
    d << "\n# The rest test's quantities (relax.lmp).\n"
      << "compute translation all ke/rigid rigid\ncompute rotation all erotate/rigid rigid\n"
      << "variable ke_per_grain equal (c_translation+c_rotation)/" << n << "\n"
      << "compute sphere all property/atom radius omegax omegay omegaz\n"
      << "variable point_speed atom sqrt(vx*vx+vy*vy+vz*vz)+c_sphere[1]*sqrt(c_sphere[2]^2+c_sphere[3]^2+c_sphere[4]^2)\n"
      << "compute fastest all reduce max v_point_speed\nvariable max_speed equal c_fastest\n"
      << "variable at_rest equal (v_ke_per_grain<" << exact(relax.kineticEnergy) << ")&&(v_max_speed<" << exact(relax.maxSpeed)
      << ")\nthermo_style custom step time v_ke_per_grain v_max_speed\nthermo 0\n"
      << "shell mkdir rest\nprint \"# rest_state time_s relaxation_s at_rest ke_per_grain_J max_speed_m_per_s step\" file rest.txt screen no\n\n"
      << (startedFrom.empty() ? "# The fill: the column falls and comes to rest.\nvariable rest_index equal 0\ninclude relax.lmp\n"
          : options.keepVelocities
              ? "# Rest state 0: the stored state " + startedFrom + ", in motion (bodies.txt), relaxed to rest.\n"
                "variable rest_index equal 0\ninclude relax.lmp\n"
              : "# Rest state 0: the stored packing " + startedFrom + ", as it is (velocities zero).\n"
                "variable rest_index equal 0\nvariable relax_start equal $(time)\nvariable reached equal 1\n"
                "run 0\ninclude rest_state.lmp\n");
    if (tap && tap->taps > 0) {
      d << "\n# " << tap->taps << " taps: Gamma = " << exact(tap->gamma) << ", A = " << exact(tap->amplitude) << " m, w = "
        << exact(tap->omega) << " rad/s, " << tap->stepsPerTap << " steps each.\n"
        << "variable taps equal " << tap->taps << "\nvariable tap loop ${taps}\nlabel tap_loop\n"
        << "  variable t0 equal $(time)\n";
      for (const TapPhase& phase : lammpsTapPhases(tap->amplitude, tap->omega, tap->stepsPerTap, dt)) {
        d << "  variable gravity equal " << exact(g) << "-" << exact(tap->amplitude * tap->omega * tap->omega) << "*sin("
          << exact(tap->omega) << "*(time-v_t0))";
        if (phase.impulse != 0.0) d << (phase.impulse > 0 ? "+" : "") << exact(phase.impulse);
        d << "\n  run " << phase.steps << "\n";
      }
      d << "  variable gravity equal " << exact(g) << "\n"
        << "  variable rest_index equal ${tap}\n  include relax.lmp\nnext tap\njump SELF tap_loop\n";
    }
    writeFile(dir / "in.interlock", d.str());

    std::ostringstream readme;
    readme << "# " << scene.fileName << " in LAMMPS\n\n"
           << "Written by `interlock export lammps` (" << options.version << "): " << n << " grains, seed " << scene.run.seed
           << ", dt = " << exact(dt) << " s.\n\n"
           << "On one core (Debian: `apt-get install lammps`):\n\n    lmp -in in.interlock\n\n"
           << "On N cores of one machine (MPI), or on a cluster through its scheduler (e.g. `srun lmp -in in.interlock`):\n\n"
           << "    mpirun -np N lmp -in in.interlock\n\n"
           << "Each rest state (0: after the fill, k: after tap k) appends a line to rest.txt (simulated time, the\n"
           << "relaxation's duration, whether it reached rest, its kinetic energy per grain and fastest point) and\n"
           << "writes every child sphere's centre and radius to rest/children.K (sorted by atom id: grain = mol).\n"
           << "The deck's header says what the time step is and how the tap is applied; docs/lammps.md in interlock\n"
           << "says what differs from interlock's engines.\n";
    writeFile(dir / "README.md", readme.str());
    out << "interlock export lammps: " << directory << ": in.interlock, relax.lmp, rest_state.lmp, grains.data (" << n * k
        << " child spheres), bodies.txt, README.md\n";
    return kExitOk;
  } catch (const std::exception& e) {
    err << "interlock export lammps: " << e.what() << "\n";
    return exitCodeFor(e);
  }
}

}  // namespace interlock::commands
