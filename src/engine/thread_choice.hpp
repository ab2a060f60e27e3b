#pragma once
// How many of its worker threads an engine uses for its next steps.
//
// Why: an engine's parallel step waits at a barrier for its slowest thread. On a machine whose
// cores another process shares (a second run, a build, a cluster neighbour), one of the threads
// is often descheduled for a whole time slice, and two threads take longer per step than one
// (docs/performance.md, "Under load"). Spinning waits make that worse and sleeping waits cost
// every quiet step a wake-up. Neither waiting policy is right for both machines, so the engine
// measures instead: it times a window of steps on all its threads and one on a single thread,
// keeps the faster, runs with it, and measures again. The choice changes only the speed: the
// engine gives the same bits for every thread count (DemEngine's determinism note), so a run
// is still a function of its scene and seed alone.
//
// Rejected: a fixed wait policy (measured above, each loses on one machine); asking the OS for
// the load average (it counts other machines' work on a shared VM and says nothing about the
// barrier); choosing once at the start (a competing job starts and stops while a run lasts
// hours).

namespace interlock::engine {

class ThreadChoice {
 public:
  /// Steps in each timed window, and between a decision and the next measurement. A window of
  /// 128 steps is 30–60 ms of a 1000-grain step (long against a time slice, short against a
  /// tap); the slower setting is tried in one window of about every 34, so it costs at most
  /// about 3% of the steps when a setting is twice as slow. (unit: steps)
  static constexpr long kWindow = 128;
  static constexpr long kRun = 4096;
  /// The other setting must be this much faster to be taken (dimensionless): two windows of
  /// the same setting differ by a few percent, and a switch on noise would cost a window each way.
  static constexpr double kMargin = 0.05;

  /// `threads`: the most the engine may use; with `adaptive` false it always uses them all.
  ThreadChoice(int threads, bool adaptive);

  /// Threads for the next step.
  int threads() const { return current_; }
  /// The step just taken with threads() lasted `seconds` (wall clock).
  void record(double seconds);

  /// Steps taken with fewer threads than the most, and changes of the choice (for the run's log).
  long stepsOnFewer() const { return stepsOnFewer_; }
  long switches() const { return switches_; }

 private:
  enum class Phase { kMeasureCurrent, kMeasureOther, kRun };
  int other() const { return current_ == most_ ? 1 : most_; }

  int most_ = 1;
  bool adaptive_ = false;
  int current_ = 1;
  Phase phase_ = Phase::kMeasureCurrent;
  long stepsInPhase_ = 0;
  double secondsInPhase_ = 0.0;
  double currentSeconds_ = 0.0;  // of the last window with current_
  long stepsOnFewer_ = 0;
  long switches_ = 0;
};

}  // namespace interlock::engine
