#pragma once
// What a run checks against the files it continues or starts from: `--resume` (the run file's
// record must be the run this command asks for, but for more taps) and `--from` (a stored
// packing of the same grains, inside the scene's container).

#include <iosfwd>
#include <string>
#include <vector>

#include "commands/run.hpp"
#include "io/run_file.hpp"
#include "protocol/run_plan.hpp"
#include "scene/scene.hpp"

namespace interlock::commands {

/// `items` joined by `separator`.
std::string join(const std::vector<std::string>& items, const char* separator);

/// What differs between two canonical scenes (scene::Scene::canonical), as "section.key: the
/// file's value against this command's", at most three keys.
std::string sceneDifference(const std::string& recorded, const std::string& asked);

/// `--resume`: the run file's record (into `record`), and the scene it continues with. What the
/// command asks for must be what the file records (scene, --set, --seed, --engine), but for the
/// number of taps, which may grow (the run is then extended; the record then describes the
/// longer run). `complete`: the file is finished and nothing is to be run. Throws on a mismatch
/// or a damaged file.
scene::Scene sceneToResume(const RunOptions& options, const std::string& outputPath, bool recordedScene,
                           const std::vector<std::string>& overrides, io::RunRecord& record, std::ostream& out,
                           bool& complete);

/// `--from RUN.h5`: put that run's last rest state into `plan.world` (velocities zeroed, or kept
/// with `keepVelocities`) and return "RUN.h5, tap k" (", velocities kept" added). The scene must have a [fill] of the same count, the same grain shape,
/// and a container that holds every child (within the overlap guard). Throws SceneError (2) if not.
std::string startingPoint(const std::string& path, protocol::RunPlan& plan, bool keepVelocities = false);

}  // namespace interlock::commands
