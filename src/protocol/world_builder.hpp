#pragma once
// From a scene to an engine-neutral world, and the time step the scene asks for.
#include <stdexcept>

#include "engine/engine.hpp"
#include "scene/scene.hpp"

namespace interlock::protocol {

/// The grain shape, container, gravity, law and initial grains of a scene. Grains come from
/// [[grains]] or, with [fill], from a random column (seeded by [run] seed). Throws
/// scene::SceneError for requests no grain or container can meet.
/// `placementProgress`: called during a long placement of the fill (PlacementSettings::progress).
engine::WorldSpec buildWorld(const scene::Scene& scene,
                             const std::function<void(std::size_t, double)>& placementProgress = {});

/// Where a grain in `state` pokes out of `container` by more than `tolerance` (unit: m):
/// "reaches through the cylinder wall", "reaches below the floor", "reaches above the lid", or
/// nullptr if every child sphere is inside. For explicit grains and `run --from` packings.
const char* outsideContainer(const geometry::GrainShape& shape, const engine::GrainState& state,
                             const engine::ContainerSpec& container, double tolerance = 0.0);

/// dt from [run] dt or [integration] dt_fraction. An explicit dt beyond the stability limit
/// of the explicit scheme for one contact, 2 sqrt(m_min / k_n), is a SceneError.
double timeStep(const scene::Scene& scene, const engine::WorldSpec& world);

}  // namespace interlock::protocol
