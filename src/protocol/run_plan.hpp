#pragma once
// The run plan: a scene resolved into everything a run needs, once. The world (grain, container,
// law, grains), the time step and the contact times it derives from, the protocol's settings,
// the observables and the effects. Past plan() nothing reads the Scene for a physical choice:
// every default, cross-check and limit that involves more than one section (the container
// against the grain, dt against the stability limit, the tap amplitude, the unit of weight) is
// decided here or in the builders it calls (world_builder.hpp); a single key's type and range are
// checked where it is read (scene.cpp), with its file and line. `interlock plan` prints a plan.

#include <optional>
#include <string>
#include <vector>

#include "engine/engine.hpp"
#include "scene/scene.hpp"

namespace interlock::protocol {

/// One tap: z = A sin(ωt) for one period, a whole number of steps.
struct TapSettings {
  long taps = 0;            ///< taps of the run
  double gamma = 0.0;       ///< Γ = A ω² / g (dimensionless)
  double omega = 0.0;       ///< 2π f (unit: rad/s)
  double amplitude = 0.0;   ///< A = Γ g / ω² (unit: m)
  double period = 0.0;      ///< 2π / ω (unit: s)
  long stepsPerTap = 0;     ///< round(period / dt)
};

/// What Protocol (and the fill's pour) needs, resolved.
struct ProtocolSettings {
  std::optional<TapSettings> tapping;
  scene::RelaxSection relax;         ///< the rest criterion (J per grain, m/s, s, s)
  double smallestChildRadius = 0.0;  ///< (unit: m)
  double maxOverlap = 0.0;           ///< the guard: a deeper contact stops the run (unit: m)
  std::optional<double> duration;    ///< scenes without a protocol: run this long (unit: s)
  std::optional<scene::FillSection> fill;
};

/// The observables computed at each rest state: only these are computed.
struct ObservableSet {
  std::vector<std::string> names;  ///< as the scene lists them (analysis/registry.hpp)
  /// Some listed observable reads the contacts (the engine refreshes them at each rest state).
  bool contacts = false;
};

struct RunPlan {
  engine::WorldSpec world;
  ProtocolSettings protocol;
  ObservableSet observables;
  std::string engine;                   ///< "dem" or "bullet"
  double dt = 0.0;                      ///< (unit: s)
  double gravity = 0.0;                 ///< g (unit: m/s²); standard gravity without [gravity], as the unit of weight
  double mass = 0.0;                    ///< of one grain (unit: kg)
  double smallestEffectiveMass = 0.0;   ///< m_min of an off-centre grain-grain contact (unit: kg)
  double contactTime = 0.0;             ///< t_c at m_min (unit: s): dt = t_c / dt_fraction
  double contactTimeCentral = 0.0;      ///< t_c of a central grain pair, m/2 (unit: s)
  double gammaContinuum = 0.0;          ///< γ_n of a central pair, continuum formula (unit: N s/m)
  double gammaWallContinuum = 0.0;      ///< γ_n of a grain on a wall (m_eff = m), continuum formula (unit: N s/m)
  double gammaStep = 0.0;               ///< γ_n of a central pair for this dt (unit: N s/m)
  std::vector<std::string> effects;     ///< what the scene simulates
};

/// Resolve `scene`. Throws scene::SceneError for requests no grain, container or step can meet.
/// `placementProgress`: see buildWorld.
RunPlan plan(const scene::Scene& scene, const std::function<void(std::size_t, double)>& placementProgress = {});

}  // namespace interlock::protocol
