#pragma once
// The paper's protocol, engine-agnostic: relax to rest, tap (one sine period of the container,
// z = A sin ωt, A = Γ g / ω²), relax again; or, for collision scenes, run for a duration.

#include <functional>
#include <limits>
#include <stdexcept>
#include <vector>

#include "engine/engine.hpp"
#include "protocol/run_plan.hpp"

namespace interlock::protocol {

/// The run became numerically unstable (a non-finite state); the message names step and grain.
class InstabilityError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct KineticState {
  double energyPerGrain = 0.0;  ///< translational + rotational (unit: J); +inf when not summed (below)
  double maxSpeed = 0.0;        ///< fastest material point: |v| + |ω| r_bound (unit: m/s)
};

/// The pile's kinetic state; throws InstabilityError on a non-finite grain. The energy is summed
/// only if the fastest point is slower than `energyBelowSpeed` (unit: m/s), else it is +inf: the
/// rest test needs both below their bounds, and a relaxation spends most of its steps with the
/// fastest point above max_speed, where the energy (a rotation per grain) would be wasted work.
KineticState kineticState(const engine::Engine& engine, const geometry::GrainShape& shape,
                          double energyBelowSpeed = std::numeric_limits<double>::infinity());

/// Where a relaxation stands: when it began and since when the pile has been still (−1: it is
/// not), so that a relaxation saved mid-way (the fill's checkpoints) continues exactly.
struct RelaxCursor {
  double start = 0.0;       ///< (unit: s)
  double restSince = -1.0;  ///< (unit: s)
  double maxSpeed = 0.0;    ///< fastest material point so far (unit: m/s)
};

struct RelaxResult {
  double duration = 0.0;     ///< simulated time to rest (unit: s)
  bool reachedRest = false;  ///< false: stopped at max_time
  double maxSpeed = 0.0;     ///< fastest material point seen during it (unit: m/s): after the fill, the landing speed
};

class Protocol {
 public:
  /// Called after every step, with the global step count.
  using StepObserver = std::function<void(const engine::Engine&, long step)>;

  /// `settings` and `dt` from the run plan (protocol::plan), `shape` the world's grain shape.
  Protocol(engine::Engine& engine, const ProtocolSettings& settings, const geometry::GrainShape& shape, double dt);

  /// Step until the pile is at rest by the [relax] criterion for min_duration, or max_time.
  RelaxResult relax();
  /// Continue the relaxation `cursor` describes; every 1024 steps `checkpoint` (if set) is
  /// called with the cursor after that step, so that the caller may save the state.
  RelaxResult relaxFrom(RelaxCursor cursor, const std::function<void(const RelaxCursor&)>& checkpoint);
  /// One tap (a whole number of steps covering one period), then relax.
  RelaxResult tap();
  /// Step for `duration` (unit: s).
  void runFor(double duration);

  /// Grains created overlapping (explicit scenes) would be shot apart by the springs, with
  /// kinetic energy ½ k δ². Instead, if some overlap exceeds 5% of the smallest child radius,
  /// step and then set every velocity to zero until the deepest overlap is below 1e-4 of that
  /// radius: an overdamped descent in which each step moves a grain by about F dt²/m, with no
  /// kinetic energy left at the end. Returns the number of such steps (0: none needed).
  long resolveInitialOverlaps();

  /// The last state that passed the guard (sampled every 1000 steps), for the failure record.
  const std::vector<engine::GrainState>& lastGoodState() const { return lastGood_; }
  double lastGoodTime() const { return lastGoodTime_; }

  void setStepObserver(StepObserver observer) { observer_ = std::move(observer); }
  long steps() const { return steps_; }
  void setSteps(long steps) { steps_ = steps; }
  double dt() const { return dt_; }
  double amplitude() const { return settings_.tapping ? settings_.tapping->amplitude : 0.0; }

 private:
  void advance();
  void guard(bool checkFinite);

  engine::Engine& engine_;
  ProtocolSettings settings_;
  const geometry::GrainShape& shape_;
  double dt_;
  long steps_ = 0;
  StepObserver observer_;
  std::vector<engine::GrainState> lastGood_;
  double lastGoodTime_ = 0.0;
};

}  // namespace interlock::protocol
