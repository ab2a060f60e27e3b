// Engine-level checks on many-grain packings, for every engine: determinism across runs and
// thread counts, and contact lists equal to an independent brute-force recount.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <set>
#include <tuple>

#include "analysis/coordination.hpp"
#include "engine/bullet/bullet_engine.hpp"
#include "engine/thread_choice.hpp"
#include "engine_fixtures.hpp"
#include "protocol/placement.hpp"
#include "protocol/protocol.hpp"

using namespace interlock;
using namespace interlock::testing;

namespace {

WorldSpec pileWorld(double phi, std::size_t n, int threads, double radius = 0.035, double speed = 0.5) {
  WorldSpec w = emptyWorld(phi);
  w.container = engine::ContainerSpec{radius, 0.0, std::nullopt};
  w.gravity = Vec3(0, 0, -9.81);
  w.threads = threads;
  protocol::PlacementSettings p;
  p.grains = n;
  p.columnRadius = radius - w.shape.boundingRadius;
  p.baseHeight = w.shape.boundingRadius * 1.05;
  p.clearance = 0.01;
  p.seed = 7;
  w.grains = protocol::randomColumn(w.shape, p);
  // Start them moving down, so the pile forms in few steps.
  for (auto& g : w.grains) g.velocity = Vec3(0, 0, -speed);
  return w;
}

std::vector<double> flatState(const engine::Engine& e) {
  std::vector<double> out;
  for (std::size_t i = 0; i < e.grainCount(); ++i) {
    const GrainState s = e.grain(i);
    for (double v : {s.position.x(), s.position.y(), s.position.z(), s.orientation.w(), s.orientation.x(),
                     s.orientation.y(), s.orientation.z(), s.velocity.x(), s.velocity.y(), s.velocity.z(),
                     s.angularVelocity.x(), s.angularVelocity.y(), s.angularVelocity.z()})
      out.push_back(v);
  }
  return out;
}

std::vector<double> runPile(const std::string& name, int threads, int steps, bool adaptive = false,
                            engine::EngineCounters* counters = nullptr) {
  WorldSpec w = pileWorld(0.621, 120, threads);
  w.adaptiveThreads = adaptive;
  auto e = engine::makeEngine(name, w);
  const double dt = engine::stableTimeStep(w, 20);
  for (int s = 0; s < steps; ++s) e->step(dt);
  if (counters) *counters = e->counters();
  return flatState(*e);
}

bool bitIdentical(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

class EnginePacking : public ::testing::TestWithParam<std::string> {};

}  // namespace

TEST_P(EnginePacking, SameSceneSameThreadsGivesSameBits) {
  const auto first = runPile(GetParam(), 1, 3000);
  const auto second = runPile(GetParam(), 1, 3000);
  EXPECT_TRUE(bitIdentical(first, second));
}

TEST_P(EnginePacking, TwoThreadsGiveTheSameBitsAsOne) {
  // Stronger than the requirement (same bits for the same thread count): each contact's force
  // is evaluated alone and summed per grain in one fixed order, whichever thread holds it. Only
  // a pile with many contacts tests the sums: 200 grains thrown down at 2 m/s in a narrow column
  // collide, land and stack within the 12,000 steps (150-200 contacts at the end); the test
  // checks that they did. Each engine's own thread split is exercised: adding the contacts of
  // another thread's grains after the thread's own (Bullet's outgoing sums moved past its wall
  // contacts) makes the two runs differ here, and not in 3000 steps of a sparser pile.
  const auto run = [&](int threads, long* contacts) {
    WorldSpec w = pileWorld(0.621, 200, threads, 0.03, 2.0);
    auto e = engine::makeEngine(GetParam(), w);
    const double dt = engine::stableTimeStep(w, 20);
    for (int s = 0; s < 12000; ++s) e->step(dt);
    e->refreshContacts();
    *contacts = 0;
    e->forEachContact([&](const engine::ContactRecord&) { ++*contacts; });
    return flatState(*e);
  };
  long contactsOne = 0, contactsTwo = 0;
  const auto one = run(1, &contactsOne);
  const auto two = run(2, &contactsTwo);
  EXPECT_GT(contactsOne, 100);
  EXPECT_EQ(contactsOne, contactsTwo);
  EXPECT_TRUE(bitIdentical(one, two));
}

// The choice fed with step times of a model machine: `oneThread` and `twoThreads` seconds a
// step. Returns the share of `steps` steps it ran on one thread; adds the time they took to
// `*seconds` if given.
double shareOnOne(engine::ThreadChoice& choice, long steps, double oneThread, double twoThreads,
                  double* seconds = nullptr) {
  const long before = choice.stepsOnFewer();
  for (long s = 0; s < steps; ++s) {
    const double t = choice.threads() == 1 ? oneThread : twoThreads;
    if (seconds) *seconds += t;
    choice.record(t);
  }
  return static_cast<double>(choice.stepsOnFewer() - before) / static_cast<double>(steps);
}

// The longest run between two trials, and so the longest the choice can stay on the slower
// setting once the machine has changed (unit: steps).
constexpr long kLongestRun = engine::ThreadChoice::kRun << engine::ThreadChoice::kMaxRunDoublings;

TEST(AdaptiveThreads, KeepsTheFasterSettingAndFollowsTheLoad) {
  // The bounds: a share of steps on the slower setting, or a cost over the faster setting held
  // fixed, of 1% over 20 of the longest runs. What the trials cost is far below that once the
  // runs between them have doubled (a trial is at most about one window of 128 steps, the runs
  // 131,072); a trial that ran its whole window whatever it measured, or runs that never
  // lengthened, cost 3% (one window in 34) and fail here.
  using engine::ThreadChoice;
  const long span = 20 * kLongestRun;
  ThreadChoice choice(2, true);
  EXPECT_EQ(choice.threads(), 1);  // it starts on one thread, the safe setting under load
  // A quiet machine (two threads 1.6x faster): two threads, but for the trials of one.
  double seconds = 0.0;
  EXPECT_LT(shareOnOne(choice, span, 0.42, 0.26, &seconds), 0.01);
  EXPECT_LT(seconds, 1.01 * 0.26 * static_cast<double>(span));
  EXPECT_EQ(choice.switches(), 1);  // from one thread to two, once
  EXPECT_EQ(choice.threads(), 2);
  // Another process arrives: two threads now slower. The first window of the run shows it,
  // and the choice moves to one thread within a few windows, without waiting for the trial.
  EXPECT_GT(shareOnOne(choice, 8 * ThreadChoice::kWindow, 0.43, 0.65), 0.5);
  EXPECT_EQ(choice.threads(), 1);
  seconds = 0.0;
  EXPECT_GT(shareOnOne(choice, span, 0.43, 0.65, &seconds), 0.99);
  EXPECT_LT(seconds, 1.01 * 0.43 * static_cast<double>(span));
  EXPECT_EQ(choice.switches(), 2);
  // It leaves: back to two within one of the longest runs and a trial.
  shareOnOne(choice, kLongestRun + 3 * ThreadChoice::kWindow, 0.42, 0.26);
  EXPECT_EQ(choice.threads(), 2);
  EXPECT_EQ(choice.switches(), 3);
  // Within the margin the setting stays where it is.
  EXPECT_LT(shareOnOne(choice, span, 0.42, 0.42 * (1.0 + 0.5 * ThreadChoice::kMargin)), 0.01);
  EXPECT_EQ(choice.switches(), 3);
}

TEST(AdaptiveThreads, ATrialOfTheSlowerSettingEndsEarly) {
  // Under load a two-thread step can take a hundred one-thread steps (a barrier waiting out
  // time slices). A trial ends once it
  // has taken longer than the window it is compared with, so even the first trial, before the
  // runs lengthen, costs about a window of one-thread steps: 1,000 steps (a benchmark's) cost
  // less than 1,000 + 2 windows of one thread. A trial that ran its whole window would cost 100
  // windows here.
  engine::ThreadChoice choice(2, true);
  double seconds = 0.0;
  EXPECT_GT(shareOnOne(choice, 1000, 0.4, 40.0, &seconds), 0.99);
  EXPECT_LT(seconds, 0.4 * (1000.0 + 2.0 * engine::ThreadChoice::kWindow));
  EXPECT_EQ(choice.threads(), 1);
  EXPECT_EQ(choice.switches(), 0);
  // Two threads 1.5x slower (a competing `yes`, measured): the trial stops after its first
  // kFirstSteps steps, which cost half as much again, so 1,000 steps cost less than 1,000 +
  // kFirstSteps of one thread. Run until it was certain to lose, it would cost 40 more.
  engine::ThreadChoice again(2, true);
  seconds = 0.0;
  shareOnOne(again, 1000, 0.4, 0.6, &seconds);
  EXPECT_LT(seconds, 0.4 * (1000.0 + engine::ThreadChoice::kFirstSteps));
  EXPECT_EQ(again.threads(), 1);
}

TEST(AdaptiveThreads, OffOrOnOneThreadItNeverChanges) {
  engine::ThreadChoice fixed(2, false), single(1, true);
  EXPECT_EQ(shareOnOne(fixed, 100000, 0.1, 9.0), 0.0);
  EXPECT_EQ(fixed.threads(), 2);
  EXPECT_EQ(shareOnOne(single, 100000, 0.1, 9.0), 0.0);
  EXPECT_EQ(single.threads(), 1);
}

TEST(AdaptiveThreads, ChangingTheCountMidRunKeepsTheBits) {
  // The adaptive choice (engine/thread_choice.hpp) starts with a window on one thread and then
  // tries two, whatever the timings say: 3000 steps hold both. Its steps must be the
  // bits of a run on one thread; a count read per parallel region instead of per step, or a
  // one-thread path that skipped a slot the next two-thread step sums, breaks them.
  engine::EngineCounters counters;
  const auto adaptive = runPile("dem", 2, 3000, true, &counters);
  EXPECT_GE(counters.stepsOnFewerThreads, engine::ThreadChoice::kWindow);
  EXPECT_LT(counters.stepsOnFewerThreads, counters.steps);
  EXPECT_TRUE(bitIdentical(adaptive, runPile("dem", 1, 3000)));
}

// Bullet's threads each hold a block of grains cut anew every step, and its contacts' history is
// laid out in canonical order for any count: a run that goes on with another thread count (the
// adaptive choice switching, or a checkpoint resumed on another machine) must continue the bits.
// Deterministically here: the dense pile of TwoThreadsGiveTheSameBitsAsOne stepped 6,000 times,
// its state moved by saveState/restoreState to an engine with the other count, 6,000 more,
// against 12,000 on one thread. (The adaptive choice's own switches are too few and too early,
// while the grains are still in flight, to test this: a history lost for the second block went
// through it unnoticed, and fails this.)
TEST(BulletThreads, AnotherThreadCountContinuesTheBits) {
  const auto world = [](int threads) {
    WorldSpec w = pileWorld(0.621, 200, threads, 0.03, 2.0);
    return w;
  };
  const double dt = engine::stableTimeStep(world(1), 20);
  auto straight = engine::makeEngine("bullet", world(1));
  for (int s = 0; s < 12000; ++s) straight->step(dt);
  for (const auto& [first, second] : {std::pair{1, 2}, std::pair{2, 1}}) {
    auto a = engine::makeEngine("bullet", world(first));
    for (int s = 0; s < 6000; ++s) a->step(dt);
    auto b = engine::makeEngine("bullet", world(second));
    b->restoreState(a->saveState());
    for (int s = 0; s < 6000; ++s) b->step(dt);
    EXPECT_TRUE(bitIdentical(flatState(*b), flatState(*straight))) << first << " then " << second << " threads";
  }
}

// A loose random pile of 200 grains of the most interlocked shape, built once with the DEM
// (dropped at 2 m/s into a 10 D cylinder, 30000 steps): the same packing for every engine.
const std::vector<GrainState>& randomPile() {
  static const std::vector<GrainState> pile = [] {
    WorldSpec w = pileWorld(0.494, 200, 2, 0.05, 2.0);
    auto e = engine::makeEngine("dem", w);
    const double dt = engine::stableTimeStep(w, 20);
    for (int s = 0; s < 30000; ++s) e->step(dt);
    std::vector<GrainState> out;
    for (std::size_t i = 0; i < e->grainCount(); ++i) out.push_back(e->grain(i));
    return out;
  }();
  return pile;
}

// The relaxation asks for the energy only below its speed bound (protocol.cpp): below it the
// energy is the full sum, bit for bit; at or above it +inf, with the same fastest point.
TEST_P(EnginePacking, KineticEnergyIsSummedOnlyBelowTheSpeedAsked) {
  WorldSpec w = pileWorld(0.621, 60, 1);
  auto e = engine::makeEngine(GetParam(), w);
  const double dt = engine::stableTimeStep(w, 20);
  for (int s = 0; s < 200; ++s) e->step(dt);
  const protocol::KineticState all = protocol::kineticState(*e, w.shape);
  ASSERT_GT(all.maxSpeed, 0.0);
  ASSERT_GT(all.energyPerGrain, 0.0);
  ASSERT_TRUE(std::isfinite(all.energyPerGrain));
  const protocol::KineticState below = protocol::kineticState(*e, w.shape, std::nextafter(all.maxSpeed, 1e300));
  EXPECT_EQ(below.energyPerGrain, all.energyPerGrain);
  EXPECT_EQ(below.maxSpeed, all.maxSpeed);
  const protocol::KineticState at = protocol::kineticState(*e, w.shape, all.maxSpeed);
  EXPECT_TRUE(std::isinf(at.energyPerGrain));
  EXPECT_EQ(at.maxSpeed, all.maxSpeed);
}

TEST_P(EnginePacking, ContactsEqualABruteForceRecount) {
  // The engine takes the pile and moves it for 300 steps; its contact list (and, for Bullet,
  // its manifolds) must then equal the O(N² K²) recount from positions and orientations.
  WorldSpec w = pileWorld(0.494, 200, 2, 0.05, 2.0);
  w.grains = randomPile();
  auto e = engine::makeEngine(GetParam(), w);
  const double dt = engine::stableTimeStep(w, 20);
  for (int s = 0; s < 300; ++s) e->step(dt);
  std::vector<GrainState> states;
  for (std::size_t i = 0; i < e->grainCount(); ++i) states.push_back(e->grain(i));
  using Key = std::tuple<int, int, int, int>;
  auto keyOf = [](const engine::ContactRecord& c) {
    return c.grainA < c.grainB ? Key{c.grainA, c.childA, c.grainB, c.childB} : Key{c.grainB, c.childB, c.grainA, c.childA};
  };
  std::set<Key> engineSet, bruteSet;
  for (const auto& c : analysis::contactsOf(*e))
    if (c.grainB >= 0) engineSet.insert(keyOf(c));
  const auto brute = analysis::bruteForceContacts(w.shape, states);
  for (const auto& c : brute) bruteSet.insert(keyOf(c));
  ASSERT_GT(bruteSet.size(), 200u) << "the pile is too loose to test anything";
  EXPECT_EQ(engineSet, bruteSet);
  const auto fromEngine = analysis::coordination(states.size(), analysis::contactsOf(*e));
  const auto fromBrute = analysis::coordination(states.size(), brute);
  EXPECT_EQ(fromEngine.contactCount, fromBrute.contactCount);
  EXPECT_EQ(fromEngine.neighbourPairs, fromBrute.neighbourPairs);
  EXPECT_GT(fromEngine.meanC, fromEngine.meanZ) << "interlocked grains touch at several child pairs";
  if (auto* b = dynamic_cast<engine::bullet::BulletEngine*>(e.get())) {
    // Z and C straight from Bullet's manifolds: one manifold per child pair.
    b->refreshContacts();
    const engine::bullet::ManifoldCounts m = b->manifoldCounts();
    EXPECT_EQ(m.contactManifolds, fromBrute.contactCount);
    EXPECT_EQ(m.neighbourPairs, fromBrute.neighbourPairs);
  }
  std::printf("  %zu grains: Z = %.3f, C = %.3f, rattlers %.3f\n", states.size(), fromEngine.meanZ, fromEngine.meanC,
              fromEngine.rattlerFraction);
}

INSTANTIATE_TEST_SUITE_P(AllEngines, EnginePacking, ::testing::ValuesIn(engine::engineNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

// The Verlet skin is a cost knob only (docs/accuracy.md, (d'); docs/bullet.md): the DEM's list
// and each Bullet grain pair's child candidates hold every child pair within 2 r + skin and are
// renewed before any pair can close that gap, so no contact is missed whatever the skin, and
// the forces are summed in a fixed order. A pile forming for 3000 steps with a skin of 1e-6
// (thinner than the impulse window's reach of a fast contact, so renewed every step), 0.05 and 2
// smallest child radii must give the same bits; a missed or late contact would change them at
// once.
class VerletSkin : public ::testing::TestWithParam<std::string> {};

TEST_P(VerletSkin, ChangesTheCostNotTheTrajectory) {
  std::vector<std::vector<double>> states;
  for (double skin : {1e-6, 0.05, 2.0}) {
    WorldSpec w = pileWorld(0.621, 120, 1);
    w.verletSkin = skin;
    auto e = engine::makeEngine(GetParam(), w);
    const double dt = engine::stableTimeStep(w, 20);
    for (int s = 0; s < 3000; ++s) e->step(dt);
    states.push_back(flatState(*e));
  }
  EXPECT_TRUE(bitIdentical(states[0], states[1])) << "skin 1e-6 against 0.05";
  EXPECT_TRUE(bitIdentical(states[1], states[2])) << "skin 0.05 against 2";
}

INSTANTIATE_TEST_SUITE_P(AllEngines, VerletSkin, ::testing::ValuesIn(engine::engineNames()),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });

namespace {
// Smallest surface gap between the children of grain A, turned by `angle` about z at the
// origin, and those of grain B at (distance, 0, 0) unturned (unit: m; < 0 when they overlap).
double childGap(const geometry::GrainShape& shape, double angle, double distance) {
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(angle, Vec3::UnitZ()).toRotationMatrix();
  double gap = 1e9;
  for (std::size_t i = 0; i < shape.childCenters.size(); ++i)
    for (std::size_t j = 0; j < shape.childCenters.size(); ++j)
      gap = std::min(gap, (turn * shape.childCenters[i] - (shape.childCenters[j] + Vec3(distance, 0, 0))).norm() -
                              shape.childRadii[i] - shape.childRadii[j]);
  return gap;
}
}  // namespace

// A grain that only spins must still meet its neighbour: its arms move although its centre does
// not. Grain A turns in place about z, from the orientation farthest from grain B (at rest, no
// gravity) to the one where an arm touches it; at the start no child pair is within the skin, so
// only a bound that counts the rotation (the DEM's child displacements, Bullet's basis change per
// grain) renews the candidates in time. B must be pushed.
TEST_P(VerletSkin, ASpinningGrainMeetsItsNeighbour) {
  WorldSpec w = emptyWorld(0.494);
  const geometry::GrainShape& shape = w.shape;
  const double skin = w.verletSkin * *std::min_element(shape.childRadii.begin(), shape.childRadii.end());
  // Over a quarter turn (the arms' symmetry) with B two bounding radii off: the closest and the
  // farthest orientation; then B's distance for a touch 2% of a child radius deep at the closest.
  double best = 0.0, bestGap = 1e9, worst = 0.0, worstGap = -1e9;
  for (int k = 0; k < 360; ++k) {
    const double a = k * M_PI / 720.0, g = childGap(shape, a, 2.0 * shape.boundingRadius);
    if (g < bestGap) best = a, bestGap = g;
    if (g > worstGap) worst = a, worstGap = g;
  }
  const double distance = 2.0 * shape.boundingRadius - (bestGap + 0.02 * shape.childRadii.back());
  ASSERT_GT(childGap(shape, worst, distance), skin) << "the arms must start out of every candidate list";
  ASSERT_LT(childGap(shape, best, distance), 0.0);
  GrainState a, b;
  a.orientation = engine::Quat(Eigen::AngleAxisd(worst, Vec3::UnitZ()));
  b.position = Vec3(distance, 0, 0);
  const double dt = engine::stableTimeStep(w, 20);
  a.angularVelocity = Vec3(0, 0, (best - worst) / (600 * dt));  // at `best` after 600 steps
  w.grains = {a, b};
  auto e = engine::makeEngine(GetParam(), w);
  for (int s = 0; s < 800; ++s) e->step(dt);
  EXPECT_GT(e->grain(1).velocity.norm(), 1e-3) << "B was never touched: the spinning arm passed through it";
}

// The fill's placement tests a candidate only against the grains in neighbouring cells of a grid
// (protocol/placement.cpp); it must place exactly what testing against every grain places. The
// reference below is that brute-force loop, with the same draws; a dense narrow column (many
// rejections, many layers) compared bit for bit. A grid that missed a neighbouring cell (cells
// narrower than a diameter, or the k offsets left out) accepts an overlapping candidate and
// changes the sequence.
TEST(Placement, TheCellGridPlacesWhatTheTestAgainstEveryGrainPlaces) {
  const WorldSpec w = emptyWorld(0.621);
  protocol::PlacementSettings p;
  p.grains = 3000;
  p.columnRadius = 0.04;
  p.baseHeight = 0.01;
  p.clearance = 0.05;
  p.seed = 11;
  const auto grid = protocol::randomColumn(w.shape, p);
  const double diameter = 2.0 * w.shape.boundingRadius * (1.0 + p.clearance);
  std::mt19937_64 rng(p.seed);
  auto uniform = [&rng]() { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<Vec3> placed;
  double layerBottom = p.baseHeight;
  while (placed.size() < p.grains) {
    int misses = 0;
    while (misses < 2000 && placed.size() < p.grains) {
      const double r = p.columnRadius * std::sqrt(uniform());
      const double phi = 2.0 * M_PI * uniform();
      const Vec3 c(r * std::cos(phi), r * std::sin(phi), layerBottom + diameter * uniform());
      bool free = true;
      for (const Vec3& q : placed) free = free && (q - c).squaredNorm() >= diameter * diameter;
      if (!free) {
        ++misses;
        continue;
      }
      misses = 0;
      uniform(), uniform(), uniform();  // the orientation's three draws
      placed.push_back(c);
    }
    layerBottom += diameter;
  }
  ASSERT_EQ(grid.size(), placed.size());
  for (std::size_t i = 0; i < placed.size(); ++i) ASSERT_EQ(grid[i].position, placed[i]) << "grain " << i;
}
