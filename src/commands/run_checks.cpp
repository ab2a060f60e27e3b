#include "commands/run_checks.hpp"

#include <algorithm>
#include <map>
#include <ostream>
#include <sstream>

#include "protocol/world_builder.hpp"

namespace interlock::commands {

std::string join(const std::vector<std::string>& items, const char* separator) {
  std::string out;
  for (const auto& s : items) out += (out.empty() ? "" : separator) + s;
  return out;
}

std::string sceneDifference(const std::string& recorded, const std::string& asked) {
  auto keys = [](const std::string& text) {
    std::map<std::string, std::string> out;
    std::string section, line;
    for (std::istringstream in(text); std::getline(in, line);) {
      if (line.empty()) continue;
      if (line.front() == '[') {
        section = line.substr(line.find_first_not_of('['), line.find(']') - line.find_first_not_of('['));
        continue;
      }
      const std::size_t eq = line.find('=');
      if (eq == std::string::npos) continue;
      std::string key = line.substr(0, eq), value = line.substr(eq + 1);
      key.erase(key.find_last_not_of(' ') + 1);
      value.erase(0, value.find_first_not_of(' '));
      out[(section.empty() ? "" : section + ".") + key] = value;
    }
    return out;
  };
  const auto a = keys(recorded), b = keys(asked);
  std::vector<std::string> differences;
  for (const auto& [key, value] : a) {
    const auto other = b.find(key);
    if (other == b.end()) differences.push_back(key + ": " + value + " in the file, absent here");
    else if (other->second != value) differences.push_back(key + ": " + value + " in the file, " + other->second + " here");
  }
  for (const auto& [key, value] : b)
    if (!a.count(key)) differences.push_back(key + ": absent in the file, " + value + " here");
  if (differences.empty()) return "the scenes differ";
  if (differences.size() > 3) {
    const std::size_t more = differences.size() - 3;
    differences.resize(3);
    differences.push_back("and " + std::to_string(more) + " more");
  }
  return join(differences, "; ");
}

scene::Scene sceneToResume(const RunOptions& options, const std::string& outputPath, bool recordedScene,
                           const std::vector<std::string>& overrides, io::RunRecord& record, std::ostream& out,
                           bool& complete) {
  record = io::readRun(outputPath);
  if (!record.damaged.empty())
    throw std::runtime_error(outputPath + ": damaged datasets (their checksums fail): " + join(record.damaged, ", ") +
                             "; the run cannot be resumed from it (`interlock analyze` reads the rest)");
  if (!record.checkpointDamage.empty())
    throw std::runtime_error(record.checkpointDamage + "; the run cannot be resumed from it. `interlock analyze` "
                             "still reads its rest states");
  if (!record.failure.empty())
    throw scene::SceneError(outputPath + " stopped on a failure (" + record.failure +
                            "); a failed run is not resumed: start it again with other settings");
  if (!record.checkpoint) throw std::runtime_error(outputPath + " has no checkpoint to resume from");
  // Strict: what this command asks for must be what the file records (scene, --set, --seed,
  // --engine), but for the number of taps, which may grow (the run is then extended).
  std::vector<std::string> recorded;
  for (std::istringstream lines(record.overrides); std::getline(lines, recorded.emplace_back());) {
  }
  recorded.pop_back();
  auto withoutTaps = [](std::vector<std::string> v) {
    v.erase(std::remove_if(v.begin(), v.end(), [](const std::string& o) { return o.rfind("tapping.taps=", 0) == 0; }),
            v.end());
    return v;
  };
  // The run this command asks for (its scene file, or the recorded scene, with its own
  // overrides) must mean the run the file holds, but for the number of taps: an override that
  // repeats a recorded value (`--seed 1` on a seed-1 run) or a scene file that differs only by
  // comments or layout asks for the same run. What differs is named.
  const scene::Scene before = scene::parseScene(record.sceneText, outputPath + ":/scene");
  const long recordedTaps = before.tapping ? before.tapping->taps : 0;
  std::vector<std::string> asked = withoutTaps(overrides);
  if (before.tapping) asked.push_back("tapping.taps=" + std::to_string(recordedTaps));
  const scene::Scene wanted = recordedScene ? scene::parseScene(record.sceneText, outputPath + ":/scene", asked)
                                            : scene::loadScene(options.scenePath, asked);
  if (wanted.canonical != before.canonical)
    throw scene::SceneError("--resume: this command asks for another run than " + outputPath + " holds (" +
                            sceneDifference(before.canonical, wanted.canonical) + "); the run is left as it is");
  if (options.taps && *options.taps < recordedTaps)
    throw scene::SceneError("--resume: --taps " + std::to_string(*options.taps) + " is fewer than the " +
                            std::to_string(recordedTaps) + " taps " + outputPath +
                            " was made for; a resume may only extend a run");
  const bool extend = options.taps && *options.taps != recordedTaps;
  if (record.complete && !extend) {
    out << "interlock run: " << outputPath << " is already complete; nothing to resume\n";
    complete = true;
    return before;
  }
  scene::Scene scene = extend ? scene::parseScene(record.sceneText, outputPath + ":/scene",
                                     {"tapping.taps=" + std::to_string(*options.taps)})
                 : before;
  if (extend) {
    // The file describes what is run: the new number of taps and overrides. The old last
    // tap's snapshot goes unless it is a regular one (as an uninterrupted run would have it).
    std::vector<std::string> kept = withoutTaps(recorded);
    kept.push_back("tapping.taps=" + std::to_string(*options.taps));
    record.overrides = join(kept, "\n");
    record.sceneText = scene.text;
    record.complete = false;
    const long every = scene.output.snapshotEvery;
    record.snapshots.erase(std::remove_if(record.snapshots.begin(), record.snapshots.end(),
                                          [&](const io::Snapshot& snap) {
                                            return snap.tap == recordedTaps && snap.tap != 0 &&
                                                   !(every > 0 && snap.tap % every == 0);
                                          }),
                           record.snapshots.end());
    out << "interlock run: extending " << outputPath << " from " << recordedTaps << " to " << *options.taps
        << " taps\n";
  }
  return scene;
}

std::string startingPoint(const std::string& path, protocol::RunPlan& plan, bool keepVelocities) {
  const io::RunRecord source = io::readRun(path);
  engine::WorldSpec& world = plan.world;
  if (!plan.protocol.fill || !plan.protocol.tapping)
    throw scene::SceneError("--from " + path + ": the scene needs [fill] (its count) and [tapping] to start from a packing");
  std::vector<engine::GrainState> grains;
  long tap = 0;
  if (source.checkpoint && !source.checkpoint->inFill && !source.checkpoint->lastRest.empty()) {
    grains = source.checkpoint->lastRest;
    tap = source.checkpoint->tapsDone;
  } else if (!source.snapshots.empty()) {
    grains = source.snapshots.back().grains;
    tap = source.snapshots.back().tap;
  } else {
    throw scene::SceneError("--from " + path + ": the run has no rest state yet");
  }
  if (static_cast<long>(grains.size()) != plan.protocol.fill->count)
    throw scene::SceneError("--from " + path + ": it holds " + std::to_string(grains.size()) + " grains, the scene's [fill] count is " +
                            std::to_string(plan.protocol.fill->count));
  bool sameShape = source.childCenters.size() == world.shape.childCenters.size();
  for (std::size_t c = 0; sameShape && c < source.childCenters.size(); ++c)
    sameShape = (source.childCenters[c] - world.shape.childCenters[c]).norm() <= 1e-9 * world.shape.diameter &&
                std::abs(source.childRadii[c] - world.shape.childRadii[c]) <= 1e-9 * world.shape.diameter;
  if (!sameShape) {
    std::ostringstream os;
    os << "--from " << path << ": its grains (phi = " << source.sphericity << ", D = " << source.diameter
       << " m) are not the scene's (phi = " << world.shape.sphericity << ", D = " << world.shape.diameter << " m)";
    throw scene::SceneError(os.str());
  }
  if (world.container) {
    // Resting grains press into the walls by far less than the overlap guard.
    const double guard = plan.protocol.maxOverlap;
    for (std::size_t i = 0; i < grains.size(); ++i)
      if (const char* where = protocol::outsideContainer(world.shape, grains[i], *world.container, guard))
        throw scene::SceneError("--from " + path + ": grain " + std::to_string(i) + " lies outside the scene's container (" +
                                where + ", radius " + std::to_string(world.container->radius) + " m)");
  }
  if (!keepVelocities)
    for (auto& g : grains) g.velocity = g.angularVelocity = engine::Vec3::Zero();
  world.grains = grains;
  return path + ", tap " + std::to_string(tap) + (keepVelocities ? ", velocities kept" : "");
}

}  // namespace interlock::commands
