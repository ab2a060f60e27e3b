#include "engine/step_team.hpp"

#include <immintrin.h>
#include <omp.h>

#include <mutex>
#include <thread>

namespace interlock::engine {
namespace {

// Spin on `ready` (with the processor's pause hint); after many turns, yield the core on each
// turn, so that a worker whose step stalls (its main thread descheduled) gives way.
template <class Ready>
void spinUntil(Ready&& ready) {
  for (long turn = 0; !ready(); ++turn) {
    if (turn < 20000) {
      _mm_pause();
    } else {
      std::this_thread::yield();
    }
  }
}

}  // namespace

void StepTeam::hold(int threads, const std::function<void()>& step) {
  if (threads <= 1 || held_) {
    step();
    return;
  }
  stop_ = false;
  failure_ = nullptr;
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    const unsigned start = generation_.load(std::memory_order_relaxed);
#pragma omp single
    {
      size_ = omp_get_num_threads();
      held_ = true;
    }  // implicit barrier: every worker sees size_ and the generation it starts from
    if (t == 0) {
      try {
        step();
      } catch (...) {
        failure_ = std::current_exception();
      }
      stop_ = true;
      generation_.fetch_add(1, std::memory_order_release);
    } else {
      unsigned seen = start;
      for (;;) {
        spinUntil([&] { return generation_.load(std::memory_order_acquire) != seen; });
        seen = generation_.load(std::memory_order_acquire);
        if (stop_) break;
        try {
          (*pass_)(t, size_);
        } catch (...) {  // handed to the main thread, which rethrows it after the pass
          std::lock_guard<std::mutex> lock(workerFailureLock_);
          if (!workerFailure_) workerFailure_ = std::current_exception();
        }
        done_.fetch_add(1, std::memory_order_release);
      }
    }
  }
  held_ = false;
  size_ = 1;
  if (failure_) std::rethrow_exception(failure_);
}

void StepTeam::forEach(int threads, const std::function<void(int, int)>& pass) {
  if (!held_) {
    for (int t = 0; t < threads; ++t) pass(t, threads);
    return;
  }
  pass_ = &pass;
  done_.store(0, std::memory_order_relaxed);
  generation_.fetch_add(1, std::memory_order_release);
  std::exception_ptr failed;
  try {
    pass(0, size_);
  } catch (...) {
    failed = std::current_exception();  // the workers still run `pass`: wait for them first
  }
  spinUntil([&] { return done_.load(std::memory_order_acquire) == size_ - 1; });
  if (!failed && workerFailure_) std::swap(failed, workerFailure_);
  if (failed) std::rethrow_exception(failed);
}

}  // namespace interlock::engine
