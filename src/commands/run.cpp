#include "commands/run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <map>
#include <ostream>
#include <sstream>
#include <tuple>

#include <cstdio>
#include <cstring>
#include <unistd.h>  // isatty

#include "analysis/coordination.hpp"
#include "analysis/observables.hpp"
#include "analysis/registry.hpp"
#include "commands/exit_codes.hpp"
#include "commands/output_guard.hpp"
#include "commands/rest_state.hpp"
#include "commands/run_checks.hpp"
#include "engine/engine.hpp"
#include "io/run_file.hpp"
#include "protocol/pour.hpp"
#include "protocol/protocol.hpp"
#include "protocol/run_plan.hpp"
#include "protocol/world_builder.hpp"
#include "scene/scene.hpp"

namespace interlock::commands {
namespace {

using Clock = std::chrono::steady_clock;


std::vector<engine::GrainState> statesOf(const engine::Engine& e) {
  std::vector<engine::GrainState> out;
  out.reserve(e.grainCount());
  for (std::size_t i = 0; i < e.grainCount(); ++i) out.push_back(e.grain(i));
  return out;
}

/// Everything measured at one rest state: the observables the scene lists (analysis/registry.hpp),
/// their /taps values and profiles, their snapshot data into `snapshot` if there is one.
using Profiles = std::map<std::string, std::vector<double>>;
std::pair<std::map<std::string, double>, Profiles> measure(const protocol::RunPlan& plan, engine::Engine& e,
                                      const std::vector<engine::GrainState>& states,
                                      const std::vector<engine::GrainState>* previous, io::Snapshot* snapshot) {
  const std::vector<engine::ContactRecord> contacts =
      plan.observables.contacts ? analysis::contactsOf(e) : std::vector<engine::ContactRecord>{};
  analysis::RestState::Inputs in;
  in.shape = &plan.world.shape;
  in.container = plan.world.container ? &*plan.world.container : nullptr;
  in.grains = &states;
  in.previous = previous;
  in.contacts = plan.observables.contacts ? &contacts : nullptr;
  in.weight = e.grainMass() * plan.gravity;
  analysis::RestState state(in);
  analysis::Measured m = analysis::measureObservables(plan.observables.names, state);
  std::pair<std::map<std::string, double>, Profiles> out{std::move(m.columns), std::move(m.profiles)};
  if (snapshot) keepSnapshotData(std::move(m), *snapshot);
  return out;
}

// Whether rest state `tap` gets a snapshot: the first, the last and every snapshot_every-th.
bool isSnapshotTap(const scene::Scene& s, long tap, long lastTap) {
  if (tap == 0 || tap == lastTap) return true;
  return s.output.snapshotEvery > 0 && tap % s.output.snapshotEvery == 0;
}

// What a new run file records about the run: the scene, its overrides, the engine and the
// build, the seed, dt, threads, the grain (exact union mass and inertia) and the container.
void identify(io::RunRecord& record, const scene::Scene& scene, const protocol::RunPlan& plan, const RunOptions& options,
              const engine::Engine& eng, const std::string& startedFrom) {
  const engine::WorldSpec& world = plan.world;
  record.sceneText = scene.text;
  record.sceneFile = scene.fileName;
  record.overrides = recordedOverrides(options);
  record.engine = plan.engine;
  record.version = options.version;
  record.effects = join(plan.effects, " ");
  record.startedFrom = startedFrom;
  record.seed = scene.run.seed;
  record.dt = plan.dt;
  record.threads = scene.integration.threads;
  record.childCenters = world.shape.childCenters;
  record.childRadii = world.shape.childRadii;
  record.mass = eng.grainMass();
  record.inertia = world.shape.inertiaOverMass * eng.grainMass();
  record.sphericity = world.shape.sphericity;
  record.diameter = world.shape.diameter;
  record.container = world.container;
}

}  // namespace

std::string threadsNote(long threads) { return std::to_string(threads) + (threads == 1 ? " thread" : " threads"); }

std::vector<std::string> runOverrides(const RunOptions& options) {
  std::vector<std::string> overrides = options.overrides;
  if (options.engine) overrides.push_back("run.engine=\"" + *options.engine + "\"");
  if (options.taps) overrides.push_back("tapping.taps=" + std::to_string(*options.taps));
  if (options.seed) overrides.push_back("run.seed=" + std::to_string(*options.seed));
  return overrides;
}

std::string recordedOverrides(const RunOptions& options) { return join(runOverrides(options), "\n"); }

namespace {

// The engine a run starts from: the plan's world, a stored packing (--from) or a slab pour.
struct Start {
  protocol::RunPlan plan;
  std::unique_ptr<engine::Engine> engine;
  std::optional<protocol::PourResult> pour;
  std::string startedFrom;  ///< "RUN.h5, tap k" for --from, else empty
};

Start startRun(const scene::Scene& scene, const RunOptions& options, std::ostream& out) {
  Start s;
  const std::size_t count = scene.fill ? static_cast<std::size_t>(scene.fill->count) : 0;
  s.plan = protocol::plan(scene, [&out, count](std::size_t placed, double seconds) {
    out << "interlock run: placing the fill: " << placed << " of " << count << " grains (" << std::lround(seconds)
        << " s)\n" << std::flush;
  });
  if (!options.from.empty() && !options.resume) {
    s.startedFrom = startingPoint(options.from, s.plan, options.keepVelocities);
    out << "interlock run: starting from " << s.startedFrom
        << (options.keepVelocities ? " (velocities kept: relaxed to rest as rest state 0)\n" : " (velocities zeroed)\n");
  } else if (s.plan.protocol.fill && s.plan.protocol.fill->batchHeight > 0.0 && !options.resume) {
    // The fill poured slab by slab (not checkpointed until its last relaxation: a kill before
    // then starts the pour again).
    out << "interlock run: pouring the fill in slabs " << s.plan.protocol.fill->batchHeight << " m tall\n" << std::flush;
    const protocol::RunPlan& plan = s.plan;
    s.pour = protocol::pourInBatches(
        plan, [&](const engine::WorldSpec& w) { return engine::makeEngine(plan.engine, w); }, {});
    s.plan.world.grains = s.pour->grains;
    out << "  " << s.pour->batches << " slabs poured (" << s.pour->batchesAtRest << " came to rest), t = " << s.pour->time
        << " s, " << s.pour->steps << " steps\n";
  }
  s.engine = engine::makeEngine(s.plan.engine, s.plan.world);
  if (s.pour) s.engine->setTime(s.pour->time);
  return s;
}

// A run after its setup. Its phases: the step observer (trajectory samples, progress), each rest
// state measured, recorded and checkpointed, the fill's checkpoints, the resume, and the reports
// of a failure and of the end.
class RunLoop {
 public:
  RunLoop(const RunOptions& options, const scene::Scene& scene, Start& start, io::RunRecord& record,
          std::string outputPath, Clock::time_point wallStart, std::ostream& out, std::ostream& err)
      : options_(options),
        scene_(scene),
        plan_(start.plan),
        engine_(*start.engine),
        pour_(start.pour),
        startedFrom_(start.startedFrom),
        record_(record),
        outputPath_(std::move(outputPath)),
        wallStart_(wallStart),
        out_(out),
        err_(err),
        proto_(*start.engine, start.plan.protocol, start.plan.world.shape, start.plan.dt),
        terminal_(isatty(STDERR_FILENO) != 0),
        totalTaps_(start.plan.protocol.tapping ? start.plan.protocol.tapping->taps : 0) {
    if (pour_) proto_.setSteps(pour_->steps);
    record_.childSpheres = scene_.output.childSpheres;
    wallBefore_ = record_.tapCount() > 0 && record_.taps.count("wall_seconds") ? record_.taps["wall_seconds"].back()
                  : record_.checkpoint && record_.checkpoint->inFill        ? record_.checkpoint->wallSeconds
                                                                            : 0.0;
  }

  /// The fill (or a stored packing's rest state), then the taps; or the [run] duration. Throws
  /// what the protocol throws.
  void run() {
    observeSteps();
    long firstTap = 1;
    if (!options_.resume && startedFrom_.empty()) {
      const long quenched = proto_.resolveInitialOverlaps();
      if (quenched > 0)
        out_ << "  initial overlaps resolved by " << quenched << " overdamped steps (velocities zeroed each step)\n";
    }
    if (options_.resume) firstTap = resume();
    if (!startedFrom_.empty() && !options_.keepVelocities) {
      // The packing as it is: rest state 0 is measured before any step.
      restState(0, protocol::RelaxResult{0.0, true, 0.0});
      firstTap = 1;
    } else if (plan_.protocol.fill && (!options_.resume || record_.checkpoint->inFill)) {
      // The fill's relaxation, or that of a stored state in motion (--keep-velocities).
      interruptAtTap(0);
      interruptFillCheckpointed(options_.resume);
      const io::Checkpoint* c = options_.resume ? &*record_.checkpoint : nullptr;
      const protocol::RelaxCursor cursor = c ? protocol::RelaxCursor{c->relaxStart, c->restSince, c->maxSpeed}
                                             : protocol::RelaxCursor{engine_.time(), -1.0, 0.0};
      restState(0, proto_.relaxFrom(cursor, [this](const protocol::RelaxCursor& at) { fillCheckpoint(at); }));
      firstTap = 1;
    }
    if (!plan_.protocol.fill) return runDuration();
    for (long tap = firstTap; tap <= totalTaps_; ++tap) {
      tapInProgress_ = tap;
      interruptAtTap(tap);
      restState(tap, proto_.tap());
    }
  }

  /// An instability: the completed rest states and checkpoint stay, with the last state that
  /// passed the guard (at most 1000 steps before the failure) as /last_good. Returns the exit code.
  int fail(const protocol::InstabilityError& e) {
    record_.lastGood = io::Snapshot{};
    record_.lastGood->tap = -1;
    record_.lastGood->grains = proto_.lastGoodState();
    record_.lastGoodTime = proto_.lastGoodTime();
    record_.failure = e.what();
    try {
      io::writeRun(outputPath_, record_);
    } catch (const std::exception& w) {
      err_ << "\ninterlock run: could not write " << outputPath_ << ": " << w.what() << "\n";
    }
    // The time in the default format: the progress line leaves the stream's own format fixed.
    std::ostringstream time;
    time << proto_.lastGoodTime();
    err_ << "\ninterlock run: " << e.what() << "\n  "
         << (record_.tapCount() == 0 ? "no rest state was completed; the last good state (t = " + time.str() +
                                           " s, /last_good) is in "
                                     : "completed rest states and the last good state (t = " + time.str() +
                                           " s, /last_good) are in ")
         << outputPath_ << "\n";
    return exitCodeFor(e);
  }

  void summary() const {
    if (options_.progress && terminal_) err_ << "\n";
    out_ << "done: " << record_.tapCount() << " rest states, " << proto_.steps() << " steps, " << std::setprecision(4)
         << engine_.time() << " s simulated in " << wallSeconds() << " s wall\n";
    const engine::EngineCounters c = engine_.counters();
    if (c.stepsOnFewerThreads > 0 && c.steps > 0) {
      // The adaptive thread choice (engine/thread_choice.hpp): its trial windows on one thread
      // (about 3% of the steps), and the stretches where one thread timed faster.
      out_ << "  threads: " << std::setprecision(3) << 100.0 * static_cast<double>(c.stepsOnFewerThreads) / c.steps
           << "% of this session's steps on one thread (trials, and where one thread timed faster: a small pile, or "
              "other processes on the cores; " << c.threadSwitches << " changes; integration.adaptive_threads)\n";
    }
    for (const char* name : {"eta", "eta_bulk", "Z", "C", "mu_r", "lambda", "C_over_lambda"}) {
      if (!record_.taps.count(name)) continue;
      const auto& column = record_.taps.at(name);
      out_ << "  " << std::left << std::setw(14) << name << " first " << std::setw(10) << column.front() << " last "
           << column.back() << "\n";
    }
  }

 private:
  double wallSeconds() const { return wallBefore_ + std::chrono::duration<double>(Clock::now() - wallStart_).count(); }

  // Trajectory samples and progress, per step.
  void observeSteps() {
    interruptNamesOutput(outputPath_);
    installInterruptHandler();
    lastPrint_ = Clock::now();
    proto_.setStepObserver([this](const engine::Engine& e, long step) {
      const long every = scene_.output.trajectoryEvery;
      if (every > 0 && step % every == 0) {
        record_.trajectory.time.push_back(e.time());
        record_.trajectory.samples.push_back(statesOf(e));
      }
      if (options_.progress && (step & 1023) == 0) progress(e, step);
    });
  }

  // On a terminal the progress line is redrawn in place every second; in a log (stderr not a
  // terminal) it is one line per rest state (restState), and the fill, often the longest
  // relaxation of a run, reports once a minute.
  void progress(const engine::Engine& e, long step) {
    const auto now = Clock::now();
    const double since = std::chrono::duration<double>(now - lastPrint_).count();
    if (!terminal_) {
      if (tapInProgress_ != 0 || since < 60.0) return;
      lastPrint_ = now;
      err_ << "  fill: t = " << std::fixed << std::setprecision(3) << e.time() << " s  steps " << step << "  wall "
           << std::setprecision(0) << wallSeconds() << " s\n" << std::flush;
      err_.unsetf(std::ios::floatfield);
      return;
    }
    if (since < 1.0) return;
    const double rate = static_cast<double>(step - lastProgress_) / since;
    lastProgress_ = step;
    lastPrint_ = now;
    err_ << "\r  tap " << tapInProgress_ << "/" << totalTaps_ << "  t = " << std::fixed << std::setprecision(3) << e.time()
         << " s  " << std::setprecision(0) << rate << " steps/s";
    if (record_.taps.count("eta")) err_ << "  eta = " << std::setprecision(4) << record_.taps["eta"].back();
    if (totalTaps_ > 0 && record_.taps.count("wall_seconds") && record_.tapCount() > 1) {
      const double perTap = record_.taps["wall_seconds"].back() / static_cast<double>(record_.tapCount());
      err_ << "  ETA " << std::setprecision(0) << perTap * static_cast<double>(totalTaps_ - tapInProgress_ + 1) << " s";
    }
    err_ << "      " << std::flush;
    err_.unsetf(std::ios::floatfield);
  }

  // Rest state `tap` (0: after the fill): measured, recorded, written with the checkpoint.
  void restState(long tap, const protocol::RelaxResult& relax) {
    const std::vector<engine::GrainState> states = statesOf(engine_);
    io::Snapshot snap;
    snap.tap = tap;
    const bool snapshotHere = isSnapshotTap(scene_, tap, totalTaps_);
    auto [values, profiles] = measure(plan_, engine_, states, tap > 0 ? &lastRest_ : nullptr, snapshotHere ? &snap : nullptr);
    values["relax_time"] = relax.duration;
    values["relax_reached_rest"] = relax.reachedRest ? 1.0 : 0.0;
    // After the fill: the landing speed (the pour's slabs included).
    values["relax_max_speed"] = tap == 0 && pour_ ? std::max(pour_->maxSpeed, relax.maxSpeed) : relax.maxSpeed;
    values["time"] = engine_.time();
    values["steps"] = static_cast<double>(proto_.steps());
    values["wall_seconds"] = wallSeconds();
    record_.addTap(values, profiles);
    if (snapshotHere) {
      snap.grains = states;
      if (record_.childSpheres) attachView(snap, plan_.world.shape);
      record_.snapshots.push_back(snap);
    }
    if (!relax.reachedRest)
      err_ << "\ninterlock run: warning: tap " << tap << " reached [relax] max_time = " << plan_.protocol.relax.maxTime
           << " s before rest; recorded with relax_reached_rest = 0\n";
    lastRest_ = states;
    record_.checkpoint = io::Checkpoint{engine_.saveState(), tap, proto_.steps(), lastRest_};
    record_.complete = tap >= totalTaps_;
    io::writeRun(outputPath_, record_);
    if (options_.progress && !terminal_) logRestState(tap, values, relax);
  }

  void logRestState(long tap, std::map<std::string, double>& values, const protocol::RelaxResult& relax) {
    const double wall = values["wall_seconds"];
    err_ << "  tap " << tap << "/" << totalTaps_ << "  t = " << std::fixed << std::setprecision(3) << engine_.time()
         << " s  steps " << proto_.steps() << "  wall " << std::setprecision(0) << wall << " s";
    if (values.count("eta")) err_ << "  eta = " << std::setprecision(4) << values["eta"];
    if (!relax.reachedRest) err_ << "  (not at rest)";
    if (tap > 0 && totalTaps_ > tap)
      err_ << "  ETA " << std::setprecision(0) << wall / static_cast<double>(tap + 1) * static_cast<double>(totalTaps_ - tap)
           << " s";
    err_ << "\n" << std::flush;
    err_.unsetf(std::ios::floatfield);
  }

  // During the fill, a checkpoint every fillCheckpointSeconds of wall time: a kill then loses at
  // most that much (saving does not touch the engine, so the run's bits do not change).
  void fillCheckpoint(const protocol::RelaxCursor& cursor) {
    if (std::chrono::duration<double>(Clock::now() - lastSave_).count() < options_.fillCheckpointSeconds) return;
    io::Checkpoint c;
    c.engineState = engine_.saveState();
    c.steps = proto_.steps();
    c.inFill = true;
    c.relaxStart = cursor.start;
    c.restSince = cursor.restSince;
    c.wallSeconds = wallSeconds();
    c.maxSpeed = cursor.maxSpeed;
    record_.checkpoint = c;
    record_.complete = false;
    io::writeRun(outputPath_, record_);
    interruptFillCheckpointed(true);
    lastSave_ = Clock::now();
  }

  // The engine, step count and last rest state from the checkpoint; returns the first tap to run.
  long resume() {
    const io::Checkpoint& c = *record_.checkpoint;
    record_.resumes += (record_.resumes.empty() ? "" : "\n") + std::string("tap ") +
                       (c.inFill ? "0 (during the fill)" : std::to_string(c.tapsDone)) + ": " + options_.version;
    engine_.restoreState(c.engineState);
    proto_.setSteps(c.steps);
    lastRest_ = c.lastRest;
    return c.tapsDone + 1;
  }

  // A scene without [fill]: one rest state after [run] duration.
  void runDuration() {
    proto_.runFor(*plan_.protocol.duration);
    const std::vector<engine::GrainState> states = statesOf(engine_);
    auto [values, profiles] = measure(plan_, engine_, states, nullptr, nullptr);
    values["time"] = engine_.time();
    values["steps"] = static_cast<double>(proto_.steps());
    values["wall_seconds"] = wallSeconds();
    record_.addTap(values, profiles);
    io::Snapshot snap;
    snap.tap = 0;
    snap.grains = states;
    if (record_.childSpheres) attachView(snap, plan_.world.shape);
    record_.snapshots.push_back(snap);
    record_.complete = true;
    io::writeRun(outputPath_, record_);
  }

  const RunOptions& options_;
  const scene::Scene& scene_;
  const protocol::RunPlan& plan_;
  engine::Engine& engine_;
  const std::optional<protocol::PourResult>& pour_;
  const std::string startedFrom_;
  io::RunRecord& record_;
  const std::string outputPath_;
  const Clock::time_point wallStart_;
  std::ostream& out_;
  std::ostream& err_;
  protocol::Protocol proto_;
  const bool terminal_;
  const long totalTaps_;
  double wallBefore_ = 0.0;
  long tapInProgress_ = 0;
  long lastProgress_ = 0;
  Clock::time_point lastPrint_ = Clock::now();
  Clock::time_point lastSave_ = Clock::now();
  std::vector<engine::GrainState> lastRest_;
};

}  // namespace

int runScene(const RunOptions& options, std::ostream& out, std::ostream& err) {
  const auto wallStart = Clock::now();
  std::string outputPath = options.output;
  // Only a resume may leave out the scene: it then continues with the scene the file records.
  const bool recordedScene = options.scenePath.empty();
  if (options.outputGiven && outputPath.empty()) {
    err << "interlock run: -o: the output path is empty\n";
    return kExitBadInput;
  }
  if (recordedScene && !(options.resume && !outputPath.empty())) {
    err << "interlock run: a scene file is required (only `--resume -o RUN.h5` may leave it out)\n";
    return kExitBadInput;
  }
  if (outputPath.empty()) outputPath = std::filesystem::path(options.scenePath).stem().string() + ".h5";

  // The output, checked before any work.
  switch (checkOutput(options, outputPath, recordedScene, out, err)) {
    case OutputCheck::kFresh: {
      RunOptions fresh = options;
      fresh.resume = false;
      return runScene(fresh, out, err);
    }
    case OutputCheck::kBadInput:
      return kExitBadInput;
    case OutputCheck::kIo:
      return kExitIo;
    case OutputCheck::kOk:
      break;
  }

  // One writer per output: a second run on it is refused while this one holds the lock.
  OutputLock lock(outputPath + ".lock");
  if (lock.openError() != 0) {
    const std::filesystem::path parent = std::filesystem::path(outputPath).parent_path();
    err << "interlock run: cannot create the lock file " << outputPath << ".lock in the directory "
        << (parent.empty() ? std::string(".") : parent.string()) << " (" << std::strerror(lock.openError()) << ")\n";
    return kExitIo;
  }
  if (!lock.held()) {
    err << "interlock run: " << outputPath << " is being written by another run (" << lock.holder()
        << "); wait for it or choose another output\n";
    return kExitBadInput;
  }
  // From here an interrupt (the placement of a large fill takes seconds) says where the run
  // stopped, and takes the lock file with it.
  interruptRemovesLock(outputPath);
  installInterruptHandler();

  // The scene (from the file with overrides, or on resume exactly as the run recorded it), the
  // plan and the engine.
  io::RunRecord record;
  scene::Scene scene;
  Start start;
  try {
    if (options.resume) {
      bool complete = false;
      scene = sceneToResume(options, outputPath, recordedScene, runOverrides(options), record, out, complete);
      if (complete) return 0;
    } else {
      scene = scene::loadScene(options.scenePath, runOverrides(options));
    }
    start = startRun(scene, options, out);
  } catch (const std::exception& e) {
    err << "interlock run: " << e.what() << "\n";
    return exitCodeFor(e);
  }

  const protocol::RunPlan& plan = start.plan;
  const std::vector<std::string>& effects = plan.effects;
  out << "interlock run: " << (options.resume ? "resuming " : "") << scene.fileName << " with engine " << plan.engine
      << ", " << plan.world.grains.size() << " grains (phi = " << plan.world.shape.sphericity << "), dt = " << plan.dt
      << " s, " << threadsNote(scene.integration.threads) << "\n"
      << "  effects: " << (effects.empty() ? "none" : join(effects, ", "))
      << "; observables: " << (scene.output.observables.empty() ? "none" : join(scene.output.observables, ", ")) << "\n"
      << "  output: " << outputPath << "\n" << std::flush;
  if (!options.resume) identify(record, scene, plan, options, *start.engine, start.startedFrom);

  RunLoop loop(options, scene, start, record, outputPath, wallStart, out, err);
  try {
    loop.run();
  } catch (const protocol::InstabilityError& e) {
    return loop.fail(e);
  } catch (const std::exception& e) {
    err << "\ninterlock run: " << e.what() << "\n";
    return exitCodeFor(e);
  }
  loop.summary();
  return 0;
}

}  // namespace interlock::commands
