#include "commands/measure.hpp"

#include <limits>
#include <map>
#include <ostream>
#include <stdexcept>
#include <vector>

#include "analysis/coordination.hpp"
#include "analysis/observables.hpp"
#include "analysis/registry.hpp"
#include "io/run_file.hpp"
#include "protocol/run_plan.hpp"
#include "commands/exit_codes.hpp"
#include "commands/rest_state.hpp"
#include "scene/scene.hpp"

namespace interlock::commands {

int measureRun(const MeasureOptions& o, std::ostream& out, std::ostream& err) {
  try {
    io::RunRecord record = io::readRun(o.file);
    if (!record.damaged.empty())  // it would be written back as its NaN stand-ins
      throw std::runtime_error(o.file + ": damaged datasets (their checksums fail): " + record.damaged.front() +
                               (record.damaged.size() > 1 ? " and " + std::to_string(record.damaged.size() - 1) + " more" : "") +
                               "; not measured");
    // The shape, container and observables of the run's own scene, as interlock would run it.
    const scene::Scene recorded = scene::parseScene(record.sceneText, o.file + ":/scene", {});
    const protocol::RunPlan plan = protocol::plan(recorded);
    // The file keeps the child-sphere view only if its scene asks for it (docs/output.md).
    record.childSpheres = recorded.output.childSpheres;
    const std::optional<engine::ContainerSpec>& container = plan.world.container;
    if (!container) throw scene::SceneError(o.file + ": the recorded scene has no [container]: no packing fraction");
    const geometry::GrainShape& shape = plan.world.shape;
    const long n = static_cast<long>(record.tapCount());
    auto column = [&](const std::string& name) -> std::vector<double>& {
      if (!record.taps.count(name)) {
        record.tapNames.push_back(name);
        record.taps[name] = std::vector<double>(static_cast<std::size_t>(n), std::numeric_limits<double>::quiet_NaN());
      }
      return record.taps[name];
    };
    std::map<long, const io::Snapshot*> byTap;
    for (const io::Snapshot& s : record.snapshots) byTap[s.tap] = &s;
    long measured = 0;
    for (io::Snapshot& snap : record.snapshots) {
      const long t = snap.tap;
      if (t < 0 || t >= n) throw std::runtime_error(o.file + ": snapshot of rest state " + std::to_string(t) +
                                                    " beyond the " + std::to_string(n) + " rest states of /taps");
      const auto i = static_cast<std::size_t>(t);
      // The run's observables on the snapshot: no contacts (the file has their forces, if the run
      // observed them), the previous rest state only if it has a snapshot too.
      analysis::RestState::Inputs in;
      in.shape = &shape;
      in.container = &*container;
      in.grains = &snap.grains;
      in.previous = t > 0 && byTap.count(t - 1) ? &byTap.at(t - 1)->grains : nullptr;
      in.recordedForces = snap.forcesObserved ? &snap.normalForcesOverWeight : nullptr;
      if (record.taps.count("C")) in.recordedMeanC = record.taps.at("C")[i];
      analysis::RestState state(in);
      analysis::Measured result = analysis::measureObservables(plan.observables.names, state, /*skipUnmet=*/true);
      const std::map<std::string, double> values = result.columns;
      for (const auto& [name, row] : result.profiles) {
        std::vector<std::vector<double>>& rows = record.profiles[name];
        rows.resize(static_cast<std::size_t>(n));
        rows[i] = row;
      }
      keepSnapshotData(std::move(result), snap);
      for (const auto& [name, value] : values) column(name)[i] = value;
      if (record.childSpheres) attachView(snap, shape);
      ++measured;
    }
    io::writeRun(o.file, record);
    out << "interlock measure: " << o.file << ": " << measured << " of " << n
        << " rest states have a snapshot and were measured (engine " << record.engine << ")\n";
    return kExitOk;
  } catch (const std::exception& e) {
    err << "interlock measure: " << e.what() << "\n";
    return exitCodeFor(e);
  }
}

}  // namespace interlock::commands
