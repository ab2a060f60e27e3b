#include "commands/compare.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <ostream>
#include <sstream>

#include "engine/engine.hpp"
#include "analysis/registry.hpp"
#include "io/run_file.hpp"
#include "commands/exit_codes.hpp"
#include "commands/json.hpp"
#include "commands/run.hpp"
#include "scene/scene.hpp"

namespace interlock::commands {
namespace {

struct Statistic {
  double mean = 0.0, standardError = 0.0;
  long n = 0;
};

Statistic statistic(const std::vector<double>& v) {
  Statistic s;
  s.n = static_cast<long>(v.size());
  if (v.empty()) return s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  if (v.size() > 1) {
    double var = 0.0;
    for (double x : v) var += (x - s.mean) * (x - s.mean);
    var /= static_cast<double>(v.size() - 1);
    s.standardError = std::sqrt(var / static_cast<double>(v.size()));
  }
  return s;
}

/// Why the run file at r.output cannot stand for the run r would make ("" when it can).
std::string unusable(const RunOptions& r) {
  const std::string sceneText = scene::loadScene(r.scenePath, runOverrides(r)).text;
  io::RunRecord record;
  try {
    record = io::readRun(r.output);
  } catch (const std::exception& e) {
    return std::string("unreadable (") + e.what() + ")";
  }
  if (!record.complete) return "the run is not complete";
  if (record.overrides != recordedOverrides(r)) return "made with different overrides";
  if (record.sceneText != sceneText) return "made from a different scene text";
  return "";
}

}  // namespace

int compare(const CompareOptions& o, std::ostream& out, std::ostream& err) {
  scene::Scene scene;
  try {
    scene = scene::loadScene(o.scenePath, o.overrides);
  } catch (const std::exception& e) {
    err << "interlock compare: " << e.what() << "\n";
    return exitCodeFor(e);
  }
  // The output directory, checked before any work (I/O error 4, naming it).
  std::error_code ec;
  std::filesystem::create_directories(o.outputDir, ec);
  if (ec || access(o.outputDir.c_str(), W_OK) != 0) {
    err << "interlock compare: cannot write into " << o.outputDir << (ec ? ": " + ec.message() : ": not writable") << "\n";
    return kExitIo;
  }
  const std::string stem = std::filesystem::path(o.scenePath).stem().string();
  const bool collision = !scene.fill;
  const long seeds = collision ? 1 : o.seeds;
  std::map<std::string, std::vector<io::RunRecord>> runs;
  std::ostream& progress = o.json ? err : out;  // with --json, stdout holds only the JSON
  for (const std::string& engine : engine::engineNames()) {
    for (long seed = 1; seed <= seeds; ++seed) {
      RunOptions r;
      r.scenePath = o.scenePath;
      r.overrides = o.overrides;
      r.engine = engine;
      r.seed = static_cast<std::uint64_t>(seed);
      r.output = o.outputDir + "/" + stem + "-" + engine + "-seed" + std::to_string(seed) + ".h5";
      r.progress = false;
      if (o.reuse && std::filesystem::exists(r.output)) {
        if (const auto reason = unusable(r); reason.empty()) {
          runs[engine].push_back(io::readRun(r.output));
          progress << "  reused " << engine << " seed " << seed << " <- " << r.output << "\n" << std::flush;
          continue;
        } else {
          progress << "  not reusing " << r.output << ": " << reason << "\n";
        }
      }
      std::ostringstream quiet;
      r.force = true;  // compare's own run files in its output directory, not reused: made anew
      const int code = runScene(r, quiet, err);
      if (code != 0) {
        err << "interlock compare: the " << engine << " run of seed " << seed << " failed (exit " << code << ")\n";
        return code;
      }
      runs[engine].push_back(io::readRun(r.output));
      progress << "  ran " << engine << " seed " << seed << " -> " << r.output << "\n" << std::flush;
    }
  }
  char line[256];
  bool failed = false;
  std::ostringstream json;  // --json: one object, written at the end
  json << "{\"scene\": " << jsonString(o.scenePath) << ", \"threshold\": " << jsonNumber(o.threshold);
  if (collision) {
    // Deterministic single collisions: the final velocities must agree to integration error.
    const auto& a = runs["dem"].front().snapshots.back().grains;
    const auto& b = runs["bullet"].front().snapshots.back().grains;
    double worst = 0.0, scale = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      worst = std::max(worst, (a[i].velocity - b[i].velocity).norm());
      scale = std::max(scale, a[i].velocity.norm());
    }
    const double relative = scale > 0.0 ? worst / scale : worst;
    std::snprintf(line, sizeof line, "final velocities: max |v_dem - v_bullet| / |v| = %.3e (tolerance %.1e)\n", relative,
                  o.collisionTolerance);
    if (!o.json) out << line;
    failed = !(relative <= o.collisionTolerance);
    json << ", \"velocity_difference\": " << jsonNumber(relative) << ", \"tolerance\": " << jsonNumber(o.collisionTolerance);
  } else {
    std::snprintf(line, sizeof line, "%-16s %-6s %22s %22s %10s\n", "observable", "tap", "dem (mean +- se)",
                  "bullet (mean +- se)", "diff/err");
    if (!o.json) out << line;
    json << ", \"seeds\": " << seeds << ", \"rows\": [";
    bool firstRow = true;
    for (const std::string& name : analysis::tableColumns()) {
      for (const bool lastTap : {false, true}) {
        std::vector<double> values[2];
        int k = 0;
        for (const std::string& engine : engine::engineNames()) {
          for (const auto& r : runs[engine]) {
            if (!r.taps.count(name)) continue;
            const auto& column = r.taps.at(name);
            const double v = lastTap ? column.back() : column.front();
            if (std::isfinite(v)) values[k].push_back(v);
          }
          ++k;
        }
        if (values[0].empty() || values[1].empty()) continue;
        const Statistic a = statistic(values[0]), b = statistic(values[1]);
        const double combined = std::sqrt(a.standardError * a.standardError + b.standardError * b.standardError);
        const double z = combined > 0.0 ? (a.mean - b.mean) / combined : (a.mean == b.mean ? 0.0 : INFINITY);
        const bool beyond = std::abs(z) > o.threshold;
        std::snprintf(line, sizeof line, "%-16s %-6s %12.5f +- %7.5f %12.5f +- %7.5f %10.2f%s\n", name.c_str(),
                      lastTap ? "last" : "0", a.mean, a.standardError, b.mean, b.standardError, z,
                      beyond ? "  <-- beyond threshold" : "");
        if (!o.json) out << line;
        json << (firstRow ? "" : ", ") << "{\"observable\": \"" << name << "\", \"tap\": \"" << (lastTap ? "last" : "0")
             << "\", \"dem\": {\"mean\": " << jsonNumber(a.mean) << ", \"se\": " << jsonNumber(a.standardError)
             << ", \"n\": " << a.n << "}, \"bullet\": {\"mean\": " << jsonNumber(b.mean)
             << ", \"se\": " << jsonNumber(b.standardError) << ", \"n\": " << b.n << "}, \"diff_over_err\": "
             << (std::isfinite(z) ? jsonNumber(z) : std::string(z > 0 ? "\"inf\"" : "\"-inf\"")) << ", \"beyond\": "
             << (beyond ? "true" : "false") << "}";
        firstRow = false;
        failed = failed || beyond;
      }
    }
    json << "]";
    if (!o.json)
      out << "threshold: |difference| <= " << o.threshold << " combined standard errors; " << seeds << " seeds per engine\n";
  }
  json << ", \"verdict\": \"" << (failed ? "DISAGREE" : "AGREE") << "\"}\n";
  out << (o.json ? json.str() : std::string(failed ? "DISAGREE\n" : "AGREE\n"));
  return failed ? 1 : 0;
}

}  // namespace interlock::commands
