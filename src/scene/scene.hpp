#pragma once
// Scene files (TOML). Each section is an effect: a scene simulates only what it declares.
// Every key has a unit and a default (the paper's value, or docs/physics.md "Units" where the paper is
// silent); unknown keys, wrong types and out-of-range values are SceneErrors that name
// file:line, the section and the key.

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "contact/contact_law.hpp"

namespace interlock::scene {

/// A bad scene: the message reads "file:line: [section] key: what is wrong".
class SceneError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// [grain]: the shape and material of every grain: the paper's family (sphericity or arm_ratio)
/// or any union of spheres (spheres).
struct GrainSection {
  std::optional<double> sphericity;  ///< φ in (0.4362, 1] (dimensionless); default 0.798 if no arm_ratio
  std::optional<double> armRatio;    ///< a = d/R in [0, 1.5) (dimensionless), instead of sphericity
  /// The grain as a union of spheres (x, y, z, radius each), instead of the family: from a CSV
  /// file (scene/spheres_file.hpp) or inline. A file is read when the scene is, and the run
  /// records its spheres inline (Scene::text), so a run never needs the file again.
  std::vector<std::array<double, 4>> spheres;
  /// Their unit: "m" (the grain is the spheres as given) or "diameters" (scaled to `diameter`).
  std::string spheresUnit;
  double diameter = 0.01;            ///< volume-equivalent diameter D (unit: m); docs/physics.md, Units
  double density = 2500.0;           ///< (unit: kg/m³); assumption: glass (docs/physics.md, Units)
};

/// [fill]: N grains placed at random in a column, then free fall and relaxation.
struct FillSection {
  std::int64_t count = 1000;   ///< number of grains (paper: 1000)
  double clearance = 0.05;     ///< gap between bounding spheres at placement (units of the bounding diameter)
  /// 0: the whole column falls at once (the paper's "gravity free fall"). > 0: the same column
  /// is poured in horizontal slabs this tall, each lowered onto the pile and relaxed to rest
  /// before the next (docs/physics.md, "The protocol") (unit: m).
  double batchHeight = 0.0;
};

/// [container]: an upright cylinder with a floor.
struct ContainerSection {
  double radius = 0.05;          ///< inner radius (unit: m); assumption: 10 D diameter (docs/physics.md, Units)
  double floorZ = 0.0;           ///< (unit: m)
  std::optional<double> lidZ;    ///< lid height (unit: m); absent: open top
};

/// [gravity]: a uniform field along -z.
/// Standard gravity (unit: m/s²): [gravity] acceleration's default, and the unit of weight a
/// scene without gravity still uses (forces in units of m g, the tap amplitude A = Γ g / ω²).
inline constexpr double kStandardGravity = 9.81;

struct GravitySection {
  double acceleration = kStandardGravity;  ///< g (unit: m/s²)
};

/// [friction]: the tangential model (`model`, default the paper's eq. 3) and its constants, read
/// into Scene::contact (contact/models.hpp lists each model's keys). Absent: the tangential
/// kernel is never called.
struct FrictionSection {
  std::string model = "viscous";  ///< a ModelKind::Tangential name of contact/models.hpp
};

/// [tapping]: z = A sin(ωt) for one period per tap, A = Γ g / ω².
struct TappingSection {
  std::int64_t taps = 500;   ///< paper: 500
  double gamma = 4.0;        ///< Γ = A ω² / g (dimensionless); paper
  double frequency = 25.0;   ///< f = ω / 2π (unit: Hz); paper
};

/// [relax]: the pile is at rest when, for min_duration, the kinetic energy per grain is below
/// kinetic_energy and no grain moves faster than max_speed. max_time ends a relaxation that
/// does not reach rest; the run reports it.
struct RelaxSection {
  double kineticEnergy = 1e-8;  ///< per grain (unit: J): 1e-8 J ~ 1.3 g at 4 mm/s
  double maxSpeed = 0.01;       ///< (unit: m/s)
  double minDuration = 0.02;    ///< (unit: s)
  double maxTime = 2.0;         ///< (unit: s)
};

/// [integration]: time step and engine knobs.
struct IntegrationSection {
  double dtFraction = 10.0;   ///< n in dt = t_c / n (docs/dashpots.md) (dimensionless), t_c of the smallest effective mass
  std::int64_t threads = 1;   ///< worker threads, the most a step uses
  /// Use the faster of all the threads and one, timed while the run goes on (engine/thread_choice.hpp).
  bool adaptiveThreads = true;
  double verletSkin = 0.1;    ///< units of the smallest child radius (dimensionless); docs/performance.md
  /// Guard: a contact deeper than this stops the run (units of the smallest child radius).
  double maxOverlap = 0.5;
};

/// [run]
struct RunSection {
  std::string engine = "bullet";  ///< "bullet" (the main engine) or "dem" (the validation reference)
  std::uint64_t seed = 1;
  std::optional<double> duration;  ///< for scenes without a protocol: simulated time (unit: s)
  std::optional<double> dt;        ///< explicit time step (unit: s) instead of dt_fraction
};

/// [[grains]]: one explicitly placed grain (collision scenes), instead of [fill].
struct ExplicitGrain {
  std::array<double, 3> position{};         ///< centroid (unit: m)
  std::array<double, 4> orientation{1, 0, 0, 0};  ///< quaternion w, x, y, z (body to world; normalised)
  std::array<double, 3> velocity{};         ///< (unit: m/s)
  std::array<double, 3> angularVelocity{};  ///< (unit: rad/s)
};

/// Every observable name [output] observables accepts: the registry's (analysis/registry.hpp).
const std::vector<std::string>& knownObservables();

/// [output]
struct OutputSection {
  std::int64_t snapshotEvery = 0;    ///< snapshot every k taps (0: only after the fill and the last tap)
  std::int64_t trajectoryEvery = 0;  ///< trajectory sample every k steps (0: none)
  /// Store the snapshots' child spheres (for the ParaView view); false keeps run files small.
  bool childSpheres = true;
  /// Observables computed at each rest state; only these are computed (default: all).
  std::vector<std::string> observables = knownObservables();
};

struct Scene {
  std::string fileName;
  std::string text;  ///< the scene as TOML after --set overrides (recorded in the output)
  /// What the scene means: every key it reads, "section.key = value", given or default, in the
  /// order read, for the sections it has (an effect's section left out stays out). Comments, the
  /// file's layout and a default written out change nothing: two scenes that ask for the same run
  /// have the same canonical text (--resume compares them).
  std::string canonical;
  /// The --set overrides applied, in order ("section.key=value").
  std::vector<std::string> overrides;
  /// Where the value of `sectionKey` ("container.radius") came from, for a message: the last
  /// --set that gives it ("--set container.radius=0.001") or replaces its section ("--set
  /// container={...}"), else the scene file.
  std::string origin(const std::string& sectionKey) const;
  GrainSection grain;
  std::optional<FillSection> fill;
  std::optional<ContainerSection> container;
  std::optional<GravitySection> gravity;
  /// The law: [contact] (always present: the normal and damping models and their constants)
  /// and [friction] (the tangential model's).
  contact::ContactLawSettings contact;
  std::optional<FrictionSection> friction;
  std::optional<TappingSection> tapping;
  RelaxSection relax;
  IntegrationSection integration;
  RunSection run;
  std::vector<ExplicitGrain> grains;  ///< [[grains]], empty when [fill] places them
  OutputSection output;

  bool observes(const std::string& name) const;

  /// The effects this scene simulates, e.g. "container gravity friction tapping".
  std::vector<std::string> effects() const;
};

/// Parse and check a scene file; `overrides` are "section.key=value" (TOML values), checked
/// like the file. Throws SceneError.
Scene loadScene(const std::string& path, const std::vector<std::string>& overrides = {});
/// The same from text (for tests); `name` stands for the file name in messages.
Scene parseScene(const std::string& text, const std::string& name, const std::vector<std::string>& overrides = {});

}  // namespace interlock::scene
