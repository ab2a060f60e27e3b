#include "commands/analyze.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <ostream>
#include <vector>

#include "analysis/observables.hpp"
#include "analysis/registry.hpp"
#include "io/run_file.hpp"
#include "commands/exit_codes.hpp"
#include "commands/json.hpp"

namespace interlock::commands {
namespace {

std::string number(double v) { return jsonNumber(v, 8); }

// The per-tap table's columns, in order (each a /taps name, or "tap"): the observables' table
// columns (analysis/registry.hpp) between the protocol's.
const std::vector<std::string> kPerTap = [] {
  std::vector<std::string> columns = {"tap", "time"};
  for (const std::string& name : analysis::tableColumns()) columns.push_back(name);
  columns.push_back("relax_reached_rest");
  return columns;
}();

// Why a summary value is NaN, in words ("" if it is not).
std::string whyNaN(const io::RunRecord& r, const std::string& name, std::size_t index) {
  if (!r.taps.count(name)) return "not observed in this run ([output] observables)";
  const double v = r.taps.at(name).at(index);
  if (std::isfinite(v)) return "";
  if (name == "mu_r" && index == 0) return "no previous rest state to rotate from";
  if (name == "eta_bulk")
    return "the core (more than 1 D from the walls, the floor and the free surface) is empty with " +
           std::to_string(r.snapshots.empty() ? 0 : r.snapshots.front().grains.size()) + " grains";
  if (name == "lambda" || name == "C_over_lambda") return "no grain-grain contact with a positive normal force";
  return "not defined at this rest state";
}

}  // namespace

int analyzeFile(const AnalyzeOptions& o, std::ostream& out, std::ostream& err) {
  const std::string& path = o.file;
  io::RunRecord r;
  try {
    r = io::readRun(path);
  } catch (const std::exception& e) {
    err << "interlock analyze: " << e.what() << "\n";
    return exitCodeFor(e);
  }
  if (!r.damaged.empty()) {
    std::string names;
    for (const std::string& d : r.damaged) names += (names.empty() ? "" : ", ") + d;
    err << "interlock analyze: warning: " << path << ": damaged datasets (their checksums fail), read as NaN: " << names
        << "\n";
  }
  if (o.upTo >= 0) {
    // The run as it stood after tap upTo: every /taps column cut there, so that the values "at
    // the last tap", μr's window and the eq. (4) fit are those of a run stopped at that tap.
    const long inFile = static_cast<long>(r.tapCount()) - 1;
    if (o.upTo > inFile) {
      if (inFile < 0)
        err << "interlock analyze: --up-to " << o.upTo << ": " << path << " holds no rest state yet (its fill did not end)\n";
      else
        err << "interlock analyze: --up-to " << o.upTo << ": " << path << " holds taps 0-" << inFile << "\n";
      return kExitBadInput;
    }
    for (auto& [name, column] : r.taps) column.resize(std::min(column.size(), static_cast<std::size_t>(o.upTo) + 1));
  }
  if (r.tapCount() == 0 && !r.failure.empty()) {
    // The fill failed before its first rest state: nothing measured, nothing to resume.
    if (o.json)
      out << "{\"file\": \"" << path << "\", \"engine\": \"" << r.engine << "\", \"sphericity\": " << number(r.sphericity)
          << ", \"complete\": false, \"taps\": -1, \"fill_in_progress\": false, \"failure\": " << jsonString(r.failure) << "}\n";
    else if (!o.perTap || !o.csv)
      out << path << ": engine " << r.engine << ", phi = " << r.sphericity << ": the fill failed before its first rest state\n"
          << "  failure: " << r.failure << "\n  the last good state is in /last_good; the run cannot be resumed\n";
    else
      for (std::size_t c = 0; c < kPerTap.size(); ++c) out << (c ? "," : "") << kPerTap[c] << (c + 1 == kPerTap.size() ? "\n" : "");
    return 0;
  }
  if (r.tapCount() == 0) {
    // Only a checkpoint of the fill so far: nothing measured yet.
    if (o.json)
      out << "{\"file\": \"" << path << "\", \"engine\": \"" << r.engine << "\", \"sphericity\": " << number(r.sphericity)
          << ", \"complete\": false, \"taps\": -1, \"fill_in_progress\": true}\n";
    else if (!o.perTap || !o.csv)
      out << path << ": engine " << r.engine << ", phi = " << r.sphericity
          << ": the fill is in progress (a checkpoint of it, no rest state yet); `interlock run --resume -o " << path
          << "` continues it\n";
    else
      for (std::size_t c = 0; c < kPerTap.size(); ++c) out << (c ? "," : "") << kPerTap[c] << (c + 1 == kPerTap.size() ? "\n" : "");
    return 0;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t rows = r.tapCount();
  auto at = [&](const std::string& name, std::size_t i) {
    if (name == "tap") return static_cast<double>(i);
    return r.taps.count(name) ? r.taps.at(name).at(i) : nan;
  };

  if (o.perTap) {
    char cell[64];
    if (o.csv) {
      for (std::size_t c = 0; c < kPerTap.size(); ++c) out << (c ? "," : "") << kPerTap[c];
      out << "\n";
      for (std::size_t i = 0; i < rows; ++i) {
        for (std::size_t c = 0; c < kPerTap.size(); ++c) {
          std::snprintf(cell, sizeof cell, "%.10g", at(kPerTap[c], i));
          out << (c ? "," : "") << cell;
        }
        out << "\n";
      }
      return 0;
    }
    out << "# " << path << ": one row per rest state (tap 0: after the fill); units in the second line\n";
    auto width = [](const std::string& c) { return static_cast<int>(std::max<std::size_t>(13, c.size()) + 1); };
    for (const std::string& c : kPerTap) {
      std::snprintf(cell, sizeof cell, "%*s", width(c), c.c_str());
      out << cell;
    }
    out << "\n";
    for (const std::string& c : kPerTap) {
      std::snprintf(cell, sizeof cell, "%*s", width(c), c == "tap" ? "-" : ("(" + io::unitsOf(c) + ")").c_str());
      out << cell;
    }
    out << "\n";
    for (std::size_t i = 0; i < rows; ++i) {
      for (const std::string& c : kPerTap) {
        std::snprintf(cell, sizeof cell, c == "tap" || c == "relax_reached_rest" ? "%*.0f" : "%*.6g", width(c), at(c, i));
        out << cell;
      }
      out << "\n";
    }
    return 0;
  }

  auto first = [&](const char* name) { return at(name, 0); };
  auto last = [&](const char* name) { return at(name, rows - 1); };
  analysis::CompactionFit fit;
  if (r.taps.count("eta")) fit = analysis::fitCompaction(r.taps["eta"]);
  else fit.message = "no eta in this run";
  const long taps = static_cast<long>(rows) - 1;
  // μr over the last 50 taps (the paper's Table I value), and the share of relaxations at rest.
  double muMean = nan;
  if (r.taps.count("mu_r") && taps >= 1) {
    const auto& mu = r.taps.at("mu_r");
    const std::size_t from = mu.size() > 51 ? mu.size() - 50 : 1;
    muMean = std::accumulate(mu.begin() + static_cast<long>(from), mu.end(), 0.0) / static_cast<double>(mu.size() - from);
  }
  double atRest = nan;
  if (r.taps.count("relax_reached_rest")) {
    const auto& rest = r.taps.at("relax_reached_rest");
    atRest = std::accumulate(rest.begin(), rest.end(), 0.0) / static_cast<double>(rest.size());
  }
  if (o.json) {
    out << "{\"file\": \"" << path << "\", \"engine\": \"" << r.engine << "\", \"sphericity\": " << number(r.sphericity)
        << ", \"complete\": " << (r.complete ? "true" : "false") << ", \"taps\": " << taps
        << ", \"up_to\": " << (o.upTo >= 0 ? std::to_string(o.upTo) : "null")
        << ", \"failure\": " << (r.failure.empty() ? "null" : jsonString(r.failure))
        << ", \"eta0\": " << number(first("eta")) << ", \"eta_last\": " << number(last("eta"))
        << ", \"eta_bulk0\": " << number(first("eta_bulk")) << ", \"eta_bulk_last\": " << number(last("eta_bulk"))
        << ", \"Z0\": " << number(first("Z")) << ", \"Z\": " << number(last("Z")) << ", \"C0\": " << number(first("C"))
        << ", \"C\": " << number(last("C")) << ", \"mu_r\": " << number(last("mu_r"))
        << ", \"mu_r_mean_last50\": " << number(muMean) << ", \"lambda0\": " << number(first("lambda"))
        << ", \"lambda\": " << number(last("lambda")) << ", \"C_over_lambda0\": " << number(first("C_over_lambda"))
        << ", \"C_over_lambda\": " << number(last("C_over_lambda"))
        << ", \"fit_converged\": " << (fit.converged ? "true" : "false")
        << ", \"eta_infinity\": " << number(fit.converged ? fit.etaInfinity : nan)
        << ", \"eta_infinity_error\": " << number(fit.converged ? fit.etaInfinityError : nan)
        << ", \"tau\": " << number(fit.converged ? fit.tau : nan)
        << ", \"tau_error\": " << number(fit.converged ? fit.tauError : nan)
        << ", \"relax_at_rest_fraction\": " << number(atRest) << ", \"steps\": " << number(last("steps"))
        << ", \"wall_seconds\": " << number(last("wall_seconds")) << ", \"units\": {\"eta\": \"1\", \"Z\": \"1\", "
        << "\"C\": \"1\", \"mu_r\": \"" << io::unitsOf("mu_r") << "\", \"lambda\": \"" << io::unitsOf("lambda")
        << "\", \"C_over_lambda\": \"" << io::unitsOf("C_over_lambda") << "\", \"tau\": \"taps\", \"wall_seconds\": \"s\"}}\n";
    return 0;
  }
  char line[256];
  out << path << ": engine " << r.engine << ", phi = " << r.sphericity << ", " << taps << " taps"
      << (o.upTo >= 0 ? " (--up-to: the run as it stood after that tap)"
          : r.complete ? " (complete)"
          : !r.failure.empty() ? " (failed)"
                               : " (in progress or interrupted)")
      << "\n";
  if (!r.failure.empty()) out << "  failure: " << r.failure << "\n";
  if (!r.checkpointDamage.empty()) out << "  warning: " << r.checkpointDamage << "; it cannot be resumed\n";
  std::snprintf(line, sizeof line, "  %-22s %14s %14s\n", "quantity (unit)", "tap 0", ("tap " + std::to_string(taps)).c_str());
  out << line;
  std::vector<std::string> notes;
  auto row = [&](const char* name, const char* label) {
    const std::string unit = io::unitsOf(name);
    const std::string text = std::string(label) + (unit == "1" ? "" : " (" + unit + ")");
    std::snprintf(line, sizeof line, "  %-22s %14.5f %14.5f\n", text.c_str(), first(name), last(name));
    out << line;
    for (std::size_t i : {std::size_t{0}, rows - 1}) {
      const std::string why = whyNaN(r, name, i);
      if (!why.empty()) notes.push_back(std::string(label) + (i == 0 ? " at tap 0" : " at the last tap") + ": " + why);
      if (rows == 1) break;
    }
  };
  row("eta", "eta");
  row("eta_bulk", "eta_bulk");
  row("Z", "Z");
  row("C", "C");
  row("mu_r", "mu_r");
  row("lambda", "lambda");
  row("C_over_lambda", "C/lambda");
  for (const std::string& n : notes) out << "  NaN: " << n << "\n";
  if (std::isfinite(muMean)) {
    std::snprintf(line, sizeof line, "  mu_r, mean of the last %ld taps: %.5f rad\n", std::min(taps, 50L), muMean);
    out << line;
  }
  if (std::isfinite(atRest)) {
    std::snprintf(line, sizeof line, "  relaxations that reached rest: %.0f of %zu; %.0f steps, %.0f s wall\n",
                  atRest * static_cast<double>(rows), rows, last("steps"), last("wall_seconds"));
    out << line;
  }
  if (fit.converged) {
    std::snprintf(line, sizeof line, "  eq. (4) fit: eta_inf = %.5f +- %.5f, tau = %.3f +- %.3f taps (eta0 = %.5f fixed)\n",
                  fit.etaInfinity, fit.etaInfinityError, fit.tau, fit.tauError, fit.eta0);
    out << line;
  } else {
    out << "  eq. (4) fit: not available: " << fit.message << "\n";
  }
  return 0;
}

}  // namespace interlock::commands
