#include "commands/bench.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <string>
#include <utility>

#include "engine/engine.hpp"
#include "io/run_file.hpp"
#include "protocol/run_plan.hpp"
#include "scene/scene.hpp"

namespace interlock::commands {

int bench(const BenchOptions& o, std::ostream& out, std::ostream& err) {
  char line[8192];  // a packing path (at most PATH_MAX, 4096) and the fields always fit
  if (!o.json) {
    out << "# ms per step on a settled packing (wall clock). broad: candidate pairs; contacts: from them to each\n"
           "# grain's force and torque (detection, law, walls, sums), split into the engine's two passes; integr:\n"
           "# moving the grains; other: the rest of the step. thr Na: the adaptive choice between N threads and one\n";
    std::snprintf(line, sizeof line, "%-34s %-7s %3s %9s %9s %9s %9s %9s  %s\n", "packing", "engine", "thr", "ms/step",
                  "broad", "contacts", "integr", "other", "contacts in the engine's passes");
    out << line;
  }
  for (const std::string& path : o.packings) {
    // Errors (an unreadable packing, a bad --set, an unknown engine) go to the command line's
    // one mapping of errors to exit codes (commands/exit_codes.hpp).
    const io::RunRecord record = io::readRun(path);
    const scene::Scene scene = scene::parseScene(record.sceneText, path + ":/scene", o.overrides);
    if (record.snapshots.empty()) {
      err << "interlock bench: " << path << " has no snapshot\n";
      return 4;
    }
    // Each fixed thread count, then (--adaptive) the choice between the most of them and one.
    std::vector<std::pair<int, bool>> settings;
    for (int threads : o.threads) settings.emplace_back(threads, false);
    if (o.adaptive && !o.threads.empty()) settings.emplace_back(*std::max_element(o.threads.begin(), o.threads.end()), true);
    for (const std::string& engineName : o.engines) {
      for (const auto& [threads, adaptive] : settings) {
        // The world and the step a run of the scene (with any --set applied) has; for the stored
        // scene dt is the run's own.
        const protocol::RunPlan plan = protocol::plan(scene);
        engine::WorldSpec world = plan.world;
        world.grains = record.snapshots.back().grains;
        const double dt = plan.dt;
        world.threads = threads;
        world.adaptiveThreads = adaptive;
        auto e = engine::makeEngine(engineName, world);
        for (int s = 0; s < 200; ++s) e->step(dt);
        const engine::StepProfile p0 = e->profile();
        const auto start = std::chrono::steady_clock::now();
        for (long s = 0; s < o.steps; ++s) e->step(dt);
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        const engine::StepProfile p1 = e->profile();
        const double n = static_cast<double>(o.steps);
        const double ms = 1e3 * seconds / n;
        const double broad = 1e3 * (p1.broadphase - p0.broadphase) / n, contacts = 1e3 * (p1.contacts() - p0.contacts()) / n,
                     integration = 1e3 * (p1.integration - p0.integration) / n;
        const double other = ms - broad - contacts - integration;
        double part[2];
        for (int i = 0; i < 2; ++i) part[i] = 1e3 * (p1.contactParts[i].seconds - p0.contactParts[i].seconds) / n;
        const char* partName[2] = {p1.contactParts[0].name, p1.contactParts[1].name};
        const engine::EngineCounters counters = e->counters();
        const double fewer = 100.0 * static_cast<double>(counters.stepsOnFewerThreads) / static_cast<double>(counters.steps);
        const std::string label = std::to_string(threads) + (adaptive ? "a" : "");
        const std::string share =
            adaptive ? "; on fewer threads: " + std::to_string(std::lround(fewer)) + "% of steps" : std::string();
        if (o.json) {
          std::snprintf(line, sizeof line,
                        "{\"packing\": \"%s\", \"grains\": %zu, \"sphericity\": %.4f, \"engine\": \"%s\", \"threads\": %d, "
                        "\"engine_threads\": %d, \"steps\": %ld, \"adaptive\": %s, \"ms_per_step\": %.5f, "
                        "\"broadphase\": %.5f, \"contacts\": %.5f, \"integration\": %.5f, \"other\": %.5f, "
                        "\"contact_parts\": {\"%s\": %.5f, \"%s\": %.5f}, "
                        "\"percent_steps_on_fewer_threads\": %.1f, \"dt\": %.6g}\n",
                        path.c_str(), world.grains.size(), record.sphericity, engineName.c_str(), threads,
                        threads, o.steps, adaptive ? "true" : "false", ms, broad,
                        contacts, integration, other, partName[0], part[0], partName[1], part[1], fewer, dt);
        } else {
          std::snprintf(line, sizeof line, "%-34s %-7s %3s %9.4f %9.4f %9.4f %9.4f %9.4f  %s %.4f, %s %.4f%s\n",
                        path.c_str(), engineName.c_str(), label.c_str(), ms, broad, contacts, integration, other,
                        partName[0], part[0], partName[1], part[1], share.c_str());
        }
        out << line << std::flush;
      }
    }
  }
  struct rusage usage {};
  getrusage(RUSAGE_SELF, &usage);
  if (o.json) {
    out << "{\"peak_rss_mb\": " << usage.ru_maxrss / 1024.0 << "}\n";
  } else {
    out << "# peak resident memory of this process (all configurations, one at a time): " << usage.ru_maxrss / 1024.0
        << " MB\n";
  }
  return 0;
}

}  // namespace interlock::commands
