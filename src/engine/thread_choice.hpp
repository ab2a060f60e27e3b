#pragma once
// How many of its worker threads an engine uses for its next steps.
//
// Why: an engine's parallel step waits at a barrier for its slowest thread. On a machine whose
// cores another process shares (a second run, a build, a cluster neighbour), one of the threads
// is often descheduled for a whole time slice, and two threads take longer per step than one
// (docs/performance.md, "Under load"). Spinning waits make that worse and sleeping waits cost
// every quiet step a wake-up. Neither waiting policy is right for both machines, so the engine
// measures instead: it times a window of steps on the setting it runs with and one on the
// other (all its threads, or one), keeps the faster, runs with it, and measures again. The
// choice changes only the speed: the engine gives the same bits for every thread count
// (DemEngine's determinism note), so a run is still a function of its scene and seed alone.
//
// What the measuring costs is bounded, so that the choice is never much slower than the better
// setting held fixed:
// - it starts on one thread, and a trial of the other setting ends as soon as it has taken
//   longer than the window it is compared with (under load a two-thread step can take ten times
//   a one-thread step; a whole window of them would cost ten windows), or, from its
//   kFirstSteps-th step on, as soon as its steps so far average slower than the kept setting's
//   by more than kDrift;
// - after each trial the other setting lost, the run before the next trial doubles (up to
//   kMaxRunDoublings), so that a machine whose state does not change pays for fewer trials;
// - a run on all the threads is also cut short, and the two measured again, when a window of it
//   is slower than the measured one by more than kDrift: another process starting shows there
//   first, and costs most there (the barrier). A run on one thread that slows down would still
//   not be faster on more; one that a departing process speeds up waits for its next trial.
//
// Rejected: a fixed wait policy (measured above, each loses on one machine); asking the OS for
// the load average (it counts other machines' work on a shared VM and says nothing about the
// barrier); choosing once at the start (a competing job starts and stops while a run lasts
// hours).

namespace interlock::engine {

class ThreadChoice {
 public:
  /// Steps in each timed window. A window of 128 steps is 30–60 ms of a 1000-grain step, long
  /// against a time slice and short against a tap. (unit: steps)
  static constexpr long kWindow = 128;
  /// Steps run with the kept setting before the first trial of the other, and after a switch
  /// or a slowdown (unit: steps); doubled after each lost trial, at most kMaxRunDoublings times
  /// (4096 · 2^5 steps: 30–60 s of a 1000-grain run between trials on a steady machine).
  static constexpr long kRun = 4096;
  static constexpr int kMaxRunDoublings = 5;
  /// The other setting must be this much faster to be taken (dimensionless): two windows of
  /// the same setting differ by a few percent, and a switch on noise would cost a window each way.
  static constexpr double kMargin = 0.05;
  /// A window of a run on all the threads this much slower than the measured one ends the run
  /// (dimensionless): the pile's own changes within a tap move a window by less (the step's
  /// cost follows the contacts and the rebuilds).
  static constexpr double kDrift = 0.3;
  /// Steps of a trial before its mean step is compared with the kept setting's (kDrift).
  static constexpr long kFirstSteps = kWindow / 8;

  /// `threads`: the most the engine may use; with `adaptive` false it always uses them all.
  ThreadChoice(int threads, bool adaptive);

  /// Threads for the next step.
  int threads() const { return current_; }
  /// The step just taken with threads() lasted `seconds` (wall clock).
  void record(double seconds);

  /// Steps taken with fewer threads than the most, and changes of the setting kept after a
  /// trial (for the run's log).
  long stepsOnFewer() const { return stepsOnFewer_; }
  long switches() const { return switches_; }

 private:
  enum class Phase { kMeasureCurrent, kMeasureOther, kRun };
  int other() const { return current_ == most_ ? 1 : most_; }
  void startPhase(Phase phase);

  int most_ = 1;
  bool adaptive_ = false;
  int current_ = 1;
  Phase phase_ = Phase::kMeasureCurrent;
  long stepsInPhase_ = 0;
  double secondsInPhase_ = 0.0;  // of the phase so far
  double windowSeconds_ = 0.0;   // of the run's current window so far
  double currentSeconds_ = 0.0;  // of the last measured window with the kept setting
  int doublings_ = 0;            // of the run length, since the last switch or slowdown
  long stepsOnFewer_ = 0;
  long switches_ = 0;
};

}  // namespace interlock::engine
