#pragma once
// From a scene to an engine-neutral world, and the time step the scene asks for.
#include <stdexcept>

#include "engine/engine.hpp"
#include "scene/scene.hpp"

namespace interlock::protocol {

/// The grain shape, container, gravity, law and initial grains of a scene. Grains come from
/// [[grains]] or, with [fill], from a random column (seeded by [run] seed). Throws
/// scene::SceneError for requests no grain or container can meet.
engine::WorldSpec buildWorld(const scene::Scene& scene);

/// dt from [run] dt or [integration] dt_fraction. An explicit dt beyond the stability limit
/// of the explicit scheme for one contact, 2 sqrt(m_min / k_n), is a SceneError.
double timeStep(const scene::Scene& scene, const engine::WorldSpec& world);

}  // namespace interlock::protocol
