#pragma once
// A team of threads held for the length of one step, for an engine whose step is many short
// parallel passes separated by serial work it does not own (Bullet's: its broadphase, a few tens
// of microseconds, between each of about ten passes over the grains).
//
// Why: OpenMP's idle threads spin for a while and then sleep (the program sets a short spin,
// GOMP_SPINCOUNT=1000, app/main.cpp, so that a loaded machine is not fought over), and a
// parallel region started after they slept pays a wake-up through the kernel. With one region a
// pass, Bullet on two threads took as long as on one (0.61–0.74 against 0.72–0.76 ms a step on
// the stored packings) and as long as spinning workers take half that (OMP_WAIT_POLICY=active:
// 0.39; docs/performance.md). Spinning for the whole run would fight any other process; here the
// workers spin only within a step, between its passes, and the engine's adaptive thread choice
// (thread_choice.hpp) drops to one thread where a competing process makes that slower.
//
// Rejected: Bullet's btITaskScheduler and btParallelFor, which are its own way to do this;
// Debian's Bullet is built without BT_THREADSAFE, and its btParallelFor calls the body on the
// calling thread with the whole range, whatever scheduler is set (its machine code: the function
// is one indirect jump to the body's forLoop; btGetOpenMPTaskScheduler returns null).

#include <atomic>
#include <exception>
#include <functional>
#include <mutex>

namespace interlock::engine {

class StepTeam {
 public:
  /// Runs `step` on the calling thread while `threads` − 1 workers wait for its passes. With one
  /// thread, or from within a held step, `step` just runs.
  void hold(int threads, const std::function<void()>& step);

  /// pass(t, n) for every t < n and returns when all are done: n = the held team's size, on its
  /// threads; outside a held step, n = `threads`, one after another on the calling thread. A pass
  /// must not depend on which thread runs a t (the results are then the same either way).
  void forEach(int threads, const std::function<void(int, int)>& pass);

 private:
  std::atomic<unsigned> generation_{0};  // a new pass, or the end of the step
  std::atomic<int> done_{0};             // workers done with the current pass
  const std::function<void(int, int)>* pass_ = nullptr;
  bool stop_ = false;
  bool held_ = false;
  int size_ = 1;
  std::exception_ptr failure_;
  std::mutex workerFailureLock_;
  std::exception_ptr workerFailure_;  // the first exception a worker's pass threw
};

}  // namespace interlock::engine
