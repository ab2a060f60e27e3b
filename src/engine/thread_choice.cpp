#include "engine/thread_choice.hpp"

#include <algorithm>

namespace interlock::engine {

ThreadChoice::ThreadChoice(int threads, bool adaptive)
    : most_(std::max(1, threads)), adaptive_(adaptive && threads > 1), current_(adaptive_ ? 1 : std::max(1, threads)) {}

void ThreadChoice::startPhase(Phase phase) {
  phase_ = phase;
  stepsInPhase_ = 0;
  secondsInPhase_ = 0.0;
  windowSeconds_ = 0.0;
}

// A cycle: a window with the kept setting, a trial of the other (the other kept only if faster
// by kMargin; the trial ends early once it is certain to lose), then a run with the kept one.
void ThreadChoice::record(double seconds) {
  if (current_ < most_) ++stepsOnFewer_;
  if (!adaptive_) return;
  ++stepsInPhase_;
  secondsInPhase_ += seconds;
  switch (phase_) {
    case Phase::kMeasureCurrent:
      if (stepsInPhase_ < kWindow) return;
      currentSeconds_ = secondsInPhase_;
      current_ = other();  // try the other setting for one window
      startPhase(Phase::kMeasureOther);
      return;
    case Phase::kMeasureOther: {
      // current_ is the setting on trial; the kept one took currentSeconds_ for a window.
      const double toWin = (1.0 - kMargin) * currentSeconds_;
      // Lost, whether the window is full or not: it has taken longer than the kept setting's
      // window, or its first steps are clearly slower than the kept setting's.
      const bool clearlySlower = stepsInPhase_ >= kFirstSteps &&
                                 secondsInPhase_ > (1.0 + kDrift) * currentSeconds_ * static_cast<double>(stepsInPhase_) /
                                                       static_cast<double>(kWindow);
      if (!(secondsInPhase_ < toWin) || clearlySlower) {
        current_ = other();
        doublings_ = std::min(doublings_ + 1, kMaxRunDoublings);
      } else if (stepsInPhase_ < kWindow) {
        return;
      } else {  // won: the trial's window is the kept setting's measure now
        ++switches_;
        currentSeconds_ = secondsInPhase_;
        doublings_ = 0;
      }
      startPhase(Phase::kRun);
      return;
    }
    case Phase::kRun: {
      windowSeconds_ += seconds;
      if (stepsInPhase_ % kWindow == 0) {
        const bool slower = windowSeconds_ > (1.0 + kDrift) * currentSeconds_;
        windowSeconds_ = 0.0;
        if (slower && current_ == most_) {  // another process on the cores, perhaps: measure now
          doublings_ = 0;
          startPhase(Phase::kMeasureCurrent);
          return;
        }
      }
      if (stepsInPhase_ >= (kRun << doublings_)) startPhase(Phase::kMeasureCurrent);
      return;
    }
  }
}

}  // namespace interlock::engine
