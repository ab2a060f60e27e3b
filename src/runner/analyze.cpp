#include "runner/analyze.hpp"

#include <cmath>
#include <cstdio>
#include <ostream>

#include "analysis/observables.hpp"
#include "io/run_file.hpp"
#include "runner/exit_codes.hpp"

namespace interlock::runner {
namespace {

std::string number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.8g", v);
  return buf;
}

}  // namespace

int analyzeFile(const std::string& path, bool json, std::ostream& out, std::ostream& err) {
  io::RunRecord r;
  try {
    r = io::readRun(path);
  } catch (const std::exception& e) {
    err << "interlock analyze: " << e.what() << "\n";
    return exitCodeFor(e);
  }
  if (r.tapCount() == 0) {
    // Only a checkpoint of the fill so far: nothing measured yet.
    if (json)
      out << "{\"file\": \"" << path << "\", \"engine\": \"" << r.engine << "\", \"sphericity\": " << number(r.sphericity)
          << ", \"complete\": false, \"taps\": -1, \"fill_in_progress\": true}\n";
    else
      out << path << ": engine " << r.engine << ", phi = " << r.sphericity
          << ": the fill is in progress (a checkpoint of it, no rest state yet); `interlock run --resume -o " << path
          << "` continues it\n";
    return 0;
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto first = [&](const char* name) { return r.taps.count(name) && !r.taps[name].empty() ? r.taps[name].front() : nan; };
  auto last = [&](const char* name) { return r.taps.count(name) && !r.taps[name].empty() ? r.taps[name].back() : nan; };
  analysis::CompactionFit fit;
  if (r.taps.count("eta")) fit = analysis::fitCompaction(r.taps["eta"]);
  else fit.message = "no eta in this run";
  const long taps = static_cast<long>(r.tapCount()) - 1;
  if (json) {
    out << "{\"file\": \"" << path << "\", \"engine\": \"" << r.engine << "\", \"sphericity\": " << number(r.sphericity)
        << ", \"complete\": " << (r.complete ? "true" : "false") << ", \"taps\": " << taps
        << ", \"eta0\": " << number(first("eta")) << ", \"eta_last\": " << number(last("eta"))
        << ", \"eta_bulk_last\": " << number(last("eta_bulk")) << ", \"Z\": " << number(last("Z"))
        << ", \"C\": " << number(last("C")) << ", \"Z0\": " << number(first("Z")) << ", \"C0\": " << number(first("C"))
        << ", \"mu_r\": " << number(last("mu_r")) << ", \"lambda\": " << number(last("lambda"))
        << ", \"C_over_lambda\": " << number(last("C_over_lambda")) << ", \"fit_converged\": "
        << (fit.converged ? "true" : "false") << ", \"eta_infinity\": " << number(fit.converged ? fit.etaInfinity : nan)
        << ", \"eta_infinity_error\": " << number(fit.converged ? fit.etaInfinityError : nan)
        << ", \"tau\": " << number(fit.converged ? fit.tau : nan)
        << ", \"tau_error\": " << number(fit.converged ? fit.tauError : nan) << ", \"wall_seconds\": " << number(last("wall_seconds"))
        << "}\n";
    return 0;
  }
  char line[256];
  out << path << ": engine " << r.engine << ", phi = " << r.sphericity << ", " << taps << " taps"
      << (r.complete ? " (complete)" : !r.failure.empty() ? " (failed)" : " (in progress or interrupted)") << "\n";
  if (!r.failure.empty()) out << "  failure: " << r.failure << "\n";
  if (!r.checkpointDamage.empty()) out << "  warning: " << r.checkpointDamage << "; it cannot be resumed\n";
  auto row = [&](const char* label, double a, double b) {
    std::snprintf(line, sizeof line, "  %-16s %10.5f   after the fill %10.5f\n", label, b, a);
    out << line;
  };
  row("eta", first("eta"), last("eta"));
  row("eta_bulk", first("eta_bulk"), last("eta_bulk"));
  row("Z", first("Z"), last("Z"));
  row("C", first("C"), last("C"));
  row("mu_r (rad)", nan, last("mu_r"));
  row("lambda (1/mg)", first("lambda"), last("lambda"));
  row("C/lambda (mg)", first("C_over_lambda"), last("C_over_lambda"));
  if (fit.converged) {
    std::snprintf(line, sizeof line, "  eq. (4) fit      eta_inf = %.5f +- %.5f, tau = %.3f +- %.3f (eta0 = %.5f fixed)\n",
                  fit.etaInfinity, fit.etaInfinityError, fit.tau, fit.tauError, fit.eta0);
    out << line;
  } else {
    out << "  eq. (4) fit      not available: " << fit.message << "\n";
  }
  return 0;
}

}  // namespace interlock::runner
