#include "engine/thread_choice.hpp"

#include <algorithm>

namespace interlock::engine {

ThreadChoice::ThreadChoice(int threads, bool adaptive)
    : most_(std::max(1, threads)), adaptive_(adaptive && threads > 1), current_(std::max(1, threads)) {}

// A cycle: a window with the current setting, a window with the other, the faster kept (the
// other only if faster by kMargin), then kRun steps with it.
void ThreadChoice::record(double seconds) {
  if (current_ < most_) ++stepsOnFewer_;
  if (!adaptive_) return;
  ++stepsInPhase_;
  secondsInPhase_ += seconds;
  const long length = phase_ == Phase::kRun ? kRun : kWindow;
  if (stepsInPhase_ < length) return;
  switch (phase_) {
    case Phase::kMeasureCurrent:
      currentSeconds_ = secondsInPhase_;
      current_ = other();  // try the other setting for one window
      phase_ = Phase::kMeasureOther;
      break;
    case Phase::kMeasureOther:
      // current_ is the setting just tried; the one before it took currentSeconds_.
      if (!(secondsInPhase_ < (1.0 - kMargin) * currentSeconds_)) {
        current_ = other();  // back to the setting before the trial
      } else {
        ++switches_;
      }
      phase_ = Phase::kRun;
      break;
    case Phase::kRun:
      phase_ = Phase::kMeasureCurrent;
      break;
  }
  stepsInPhase_ = 0;
  secondsInPhase_ = 0.0;
}

}  // namespace interlock::engine
