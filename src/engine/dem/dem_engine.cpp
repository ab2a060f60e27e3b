#include "engine/dem/dem_engine.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <omp.h>

namespace interlock::engine {
namespace {

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace

DemEngine::DemEngine(const WorldSpec& spec) {
  const geometry::GrainShape& shape = spec.shape;
  if (shape.childCenters.empty()) throw std::invalid_argument("dem: the grain shape has no children");
  mass_ = spec.density * shape.volume;
  if (!(mass_ > 0.0)) throw std::invalid_argument("dem: grain mass must be positive (density, volume)");

  // Principal frame: diagonalise the union's inertia (isotropic for this family, but the
  // integrator does not rely on it).
  const PrincipalFrame frame = principalFrame(shape, mass_);
  const Eigen::Matrix3d axes = frame.axes;
  principalInertia_ = frame.moments;
  principalToBody_ = Quat(axes);
  isotropic_ = (principalInertia_.maxCoeff() - principalInertia_.minCoeff()) <= 1e-9 * principalInertia_.maxCoeff();
  isotropicInverseInertia_ = 3.0 / principalInertia_.sum();
  childrenPerGrain_ = static_cast<int>(shape.childCenters.size());
  for (std::size_t c = 0; c < shape.childCenters.size(); ++c) {
    bodyChildren_.push_back(axes.transpose() * shape.childCenters[c]);
    childRadius_.push_back(shape.childRadii[c]);
    boundingRadius_ = std::max(boundingRadius_, shape.childCenters[c].norm() + shape.childRadii[c]);
  }
  childOffset_ = shape.maxChildOffset;
  mobility_ = contact::bodyMobility(mass_, principalInertia_.minCoeff(), shape.maxChildOffset, boundingRadius_, spec.law);
  laws_ = contact::StepLaws(mass_, mobility_.normal, spec.law);
  skin_ = spec.verletSkin * *std::min_element(childRadius_.begin(), childRadius_.end());
  if (!(skin_ > 0.0)) throw std::invalid_argument("dem: the Verlet skin must be positive");

  container_ = spec.container;
  if (container_) counters_.wallObjects = container_->lidZ ? 3 : 2;
  if (spec.gravity) {
    gravity_ = *spec.gravity;
    counters_.gravity = true;
  }
  threads_ = ThreadChoice(spec.threads, spec.adaptiveThreads);
  setGrains(spec.grains);
}

GrainState DemEngine::grain(std::size_t i) const {
  GrainState s;
  s.position = position_[i];
  s.orientation = (orientation_[i] * principalToBody_.conjugate()).normalized();
  s.velocity = velocity_[i];
  s.angularVelocity = angularVelocity_[i];
  return s;
}

void DemEngine::setGrains(const std::vector<GrainState>& grains) {
  const std::size_t n = grains.size();
  position_.resize(n);
  velocity_.resize(n);
  angularMomentum_.resize(n);
  angularVelocity_.resize(n);
  force_.assign(n, Vec3::Zero());
  torque_.assign(n, Vec3::Zero());
  orientation_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    position_[i] = grains[i].position;
    velocity_[i] = grains[i].velocity;
    orientation_[i] = (grains[i].orientation.normalized() * principalToBody_).normalized();
    const Eigen::Matrix3d r = orientation_[i].toRotationMatrix();
    angularMomentum_[i] = r * principalInertia_.asDiagonal() * r.transpose() * grains[i].angularVelocity;
    angularVelocity_[i] = grains[i].angularVelocity;
  }
  predictedVelocity_ = velocity_;
  predictedAngularVelocity_ = angularVelocity_;
  childWorld_.resize(n * static_cast<std::size_t>(childrenPerGrain_));
  wallResults_.assign(childWorld_.size(), {});
  wallActive_.assign(childWorld_.size(), {0, 0, 0});
  worldChildRadius_.resize(childWorld_.size());
  for (std::size_t c = 0; c < childWorld_.size(); ++c)
    worldChildRadius_[c] = childRadius_[c % static_cast<std::size_t>(childrenPerGrain_)];
  nearWall_.assign(n, 0);
  contactCount_.assign(n, 0);
  closingReach_ = 0.0;
  updateChildPositions();
  pairs_.clear();
  rebuildNeighbourList();
  std::fill(pairActive_.begin(), pairActive_.end(), 0);
  computeForces(0.0);
}

// Layout: per grain x(3) q(4: w x y z) v(3) L(3) F(3) T(3) contacts(1) = 20 doubles; then time
// and pose (3); then the law's history of the contacts of the last force evaluation: their
// count, and per pair (child a, child b, h) and per wall entry (3 child + wall, h), h the
// law's historySize values (the paper's law: F_t and the normal dashpot's force).
// Child indices are below 2^53, exact as doubles.
std::vector<double> DemEngine::saveState() const {
  std::vector<double> out;
  out.reserve(position_.size() * 20 + 5);
  for (std::size_t i = 0; i < position_.size(); ++i) {
    const Quat& q = orientation_[i];
    for (double v : {position_[i].x(), position_[i].y(), position_[i].z(), q.w(), q.x(), q.y(), q.z(),
                     velocity_[i].x(), velocity_[i].y(), velocity_[i].z(), angularMomentum_[i].x(),
                     angularMomentum_[i].y(), angularMomentum_[i].z(), force_[i].x(), force_[i].y(), force_[i].z(),
                     torque_[i].x(), torque_[i].y(), torque_[i].z(), static_cast<double>(contactCount_[i])})
      out.push_back(v);
  }
  out.push_back(time_);
  out.push_back(pose_.offset);
  out.push_back(pose_.velocity);
  const long h = laws_.grain().historySize;
  const std::size_t pairCountAt = out.size();
  out.push_back(0.0);
  for (std::size_t p = 0; p < pairs_.size(); ++p) {
    if (!pairActive_[p]) continue;
    out.push_back(double(pairs_[p].a));
    out.push_back(double(pairs_[p].b));
    out.insert(out.end(), pairResults_[p].history.values.begin(), pairResults_[p].history.values.begin() + h);
    out[pairCountAt] += 1.0;
  }
  const std::size_t wallCountAt = out.size();
  out.push_back(0.0);
  const std::size_t k = static_cast<std::size_t>(childrenPerGrain_);
  for (std::size_t c = 0; c < wallResults_.size(); ++c) {
    if (!nearWall_[c / k]) continue;
    for (int w = 0; w < 3; ++w) {
      if (!wallActive_[c][w]) continue;
      out.push_back(double(3 * c + static_cast<std::size_t>(w)));
      out.insert(out.end(), wallResults_[c][w].history.values.begin(), wallResults_[c][w].history.values.begin() + h);
      out[wallCountAt] += 1.0;
    }
  }
  return out;
}

void DemEngine::restoreState(const std::vector<double>& state) {
  const std::size_t n = position_.size();
  const std::size_t head = n * 20 + 3;
  auto corrupt = [] { throw std::invalid_argument("dem: checkpoint does not match this world"); };
  if (state.size() < head + 2) corrupt();
  for (std::size_t i = 0; i < n; ++i) {
    const double* s = &state[i * 20];
    position_[i] = Vec3(s[0], s[1], s[2]);
    orientation_[i] = Quat(s[3], s[4], s[5], s[6]);
    velocity_[i] = Vec3(s[7], s[8], s[9]);
    angularMomentum_[i] = Vec3(s[10], s[11], s[12]);
    force_[i] = Vec3(s[13], s[14], s[15]);
    torque_[i] = Vec3(s[16], s[17], s[18]);
    contactCount_[i] = static_cast<int>(s[19]);
    refreshAngularVelocity(i);
  }
  time_ = state[n * 20];
  pose_ = {state[n * 20 + 1], state[n * 20 + 2]};
  const std::size_t pairEntries = static_cast<std::size_t>(state[head]);
  const std::size_t h = static_cast<std::size_t>(laws_.grain().historySize);
  const std::size_t wallAt = head + 1 + (2 + h) * pairEntries;
  if (state.size() < wallAt + 1) corrupt();
  const std::size_t wallEntries = static_cast<std::size_t>(state[wallAt]);
  if (state.size() != wallAt + 1 + (1 + h) * wallEntries) corrupt();

  predictedVelocity_ = velocity_;
  predictedAngularVelocity_ = angularVelocity_;
  updateChildPositions();
  rebuildNeighbourList();
  // Contact records of this state (for the analysis), then the history and forces the next
  // step starts from, exactly as saved.
  const std::vector<Vec3> force = force_, torque = torque_;
  const std::vector<int> counts = contactCount_;
  closingReach_ = 0.0;
  computeForces(0.0);
  force_ = force;
  torque_ = torque;
  contactCount_ = counts;
  std::fill(pairActive_.begin(), pairActive_.end(), 0);
  for (std::size_t e = 0; e < pairEntries; ++e) {
    const double* s = &state[head + 1 + (2 + h) * e];
    const ChildPair key{static_cast<int>(s[0]), static_cast<int>(s[1])};
    auto it = std::lower_bound(pairs_.begin(), pairs_.end(), key, [](const ChildPair& x, const ChildPair& y) {
      return x.a != y.a ? x.a < y.a : x.b < y.b;
    });
    if (it == pairs_.end() || it->a != key.a || it->b != key.b) corrupt();
    const std::size_t p = static_cast<std::size_t>(it - pairs_.begin());
    pairActive_[p] = 1;
    std::copy(s + 2, s + 2 + h, pairResults_[p].history.values.begin());
  }
  for (auto& active : wallActive_) active = {0, 0, 0};
  const std::size_t k = static_cast<std::size_t>(childrenPerGrain_);
  for (std::size_t e = 0; e < wallEntries; ++e) {
    const double* s = &state[wallAt + 1 + (1 + h) * e];
    const std::size_t index = static_cast<std::size_t>(s[0]);
    if (index / 3 >= wallResults_.size()) corrupt();
    PairResult& r = wallResults_[index / 3][index % 3];
    wallActive_[index / 3][index % 3] = 1;
    std::copy(s + 1, s + 1 + h, r.history.values.begin());
    nearWall_[index / 3 / k] = 1;
  }
}

void DemEngine::setContainerDrive(ContainerDrive drive) {
  drive_ = std::move(drive);
  counters_.drive = static_cast<bool>(drive_);
  if (!drive_) pose_ = {};
}

void DemEngine::refreshAngularVelocity(std::size_t i) {
  if (isotropic_) {
    angularVelocity_[i] = angularMomentum_[i] * isotropicInverseInertia_;
    return;
  }
  const Vec3 lb = orientation_[i].conjugate() * angularMomentum_[i];
  angularVelocity_[i] = orientation_[i] * lb.cwiseQuotient(principalInertia_);
}

void DemEngine::rotateFreely(std::size_t i, double dt) {
  orientation_[i] = engine::rotateFreely(orientation_[i], angularMomentum_[i], principalInertia_, isotropic_, dt);
}

// One grain's half kick: v += (F/m + g) dt/2, L += T dt/2.
void DemEngine::kick(std::size_t i, double halfDt) {
  velocity_[i] += (force_[i] * (1.0 / mass_) + gravity_) * halfDt;
  angularMomentum_[i] += torque_[i] * halfDt;
}

// The dashpot and the tangential law need the velocity at t + dt, where the positions are;
// the Verlet state holds it at t + dt/2. Extrapolating with the previous step's forces
// makes the velocity-dependent forces second order as well (the restitution error falls
// as dt² instead of dt; see the head-on convergence test).
void DemEngine::predictVelocity(std::size_t i, double halfDt) {
  predictedVelocity_[i] = velocity_[i] + (force_[i] * (1.0 / mass_) + gravity_) * halfDt;
  if (isotropic_) {
    predictedAngularVelocity_[i] = (angularMomentum_[i] + torque_[i] * halfDt) * isotropicInverseInertia_;
    return;
  }
  const Vec3 lb = orientation_[i].conjugate() * (angularMomentum_[i] + torque_[i] * halfDt);
  predictedAngularVelocity_[i] = orientation_[i] * lb.cwiseQuotient(principalInertia_);
}

void DemEngine::placeChildren(std::size_t i) {
  const Eigen::Matrix3d r = orientation_[i].toRotationMatrix();
  const std::size_t k = static_cast<std::size_t>(childrenPerGrain_);
  for (std::size_t c = 0; c < k; ++c) childWorld_[i * k + c] = position_[i] + r * bodyChildren_[c];
}

EngineCounters DemEngine::counters() const {
  EngineCounters c = counters_;
  c.stepsOnFewerThreads = threads_.stepsOnFewer();
  c.threadSwitches = threads_.switches();
  return c;
}

void DemEngine::step(double dt) {
  const auto stepStart = Clock::now();
  auto start = stepStart;
  const int threads = threads_.threads();  // for the whole step: computeForces reads the same
  time_ += dt;
  if (drive_) pose_ = drive_(time_);
  // Kick, drift, rotate, place the children, extrapolate the velocities: all per grain, in one
  // parallel region (short regions cost more in fork/join than they compute). The same loop
  // bounds the largest child displacement since the neighbour list was built, and finds the fastest
  // material point (for the reach of the contacts' impulse window).
  const long n = static_cast<long>(position_.size());
  double moved = 0.0, fastest = 0.0;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(max : moved, fastest)
  for (long g = 0; g < n; ++g) {
    const std::size_t i = static_cast<std::size_t>(g);
    kick(i, 0.5 * dt);
    position_[i] += velocity_[i] * dt;
    rotateFreely(i, dt);
    refreshAngularVelocity(i);
    placeChildren(i);
    predictVelocity(i, 0.5 * dt);
    fastest = std::max(fastest, predictedVelocity_[i].norm() + predictedAngularVelocity_[i].norm() * boundingRadius_);
    // A child at c from the centre has moved by |Δx + (R(q) - R(q_build)) c| <= |Δx| + 2 sin(θ/2) |c|,
    // θ the angle between the orientations, and 2 sin(θ/2) <= 2 |q - ±q_build| (unit quaternions,
    // the sign that makes their dot product positive): nearly tight for the small turns between
    // rebuilds.
    const Quat& built = orientationAtBuild_[i];
    const double sign = orientation_[i].dot(built) < 0.0 ? -1.0 : 1.0;
    const double turn = (orientation_[i].coeffs() - sign * built.coeffs()).norm();
    moved = std::max(moved, (position_[i] - positionAtBuild_[i]).norm() + 2.0 * turn * childOffset_);
  }
  // Two grains close at most at the sum of their fastest points; a wall adds its own speed.
  closingReach_ = contact::windowReach(2.0 * fastest + std::abs(pose_.velocity), dt);
  profile_.integration += secondsSince(start);

  // A pair missing from the list was a skin apart when it was built and has closed by at most
  // twice the largest displacement since: rebuild before the window could reach such a pair.
  // (A reach beyond the skin itself, closing speeds of skin/dt ~ 300 m/s, would outrun any
  // list; the run's overlap guard stops such a run first.)
  if (2.0 * moved + closingReach_ > skin_) {
    start = Clock::now();
    rebuildNeighbourList();
    profile_.broadphase += secondsSince(start);
  }
  computeForces(dt);

  start = Clock::now();
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long g = 0; g < n; ++g) {
    kick(static_cast<std::size_t>(g), 0.5 * dt);
    refreshAngularVelocity(static_cast<std::size_t>(g));
  }
  profile_.integration += secondsSince(start);
  ++counters_.steps;
  threads_.record(secondsSince(stepStart));
}

void DemEngine::updateChildPositions() {
  const long n = static_cast<long>(position_.size());
  const int threads = threads_.threads();
#pragma omp parallel for schedule(static) num_threads(threads)
  for (long i = 0; i < n; ++i) placeChildren(static_cast<std::size_t>(i));
}

void DemEngine::rebuildNeighbourList() {
  ++counters_.neighbourRebuilds;
  positionAtBuild_ = position_;
  orientationAtBuild_ = orientation_;
  // The active pairs' history moves to the new list (both sorted by (a, b)).
  struct History {
    ChildPair pair;
    contact::ContactHistory history;
  };
  std::vector<History> history;
  for (std::size_t p = 0; p < pairs_.size(); ++p)
    if (pairActive_[p]) history.push_back({pairs_[p], pairResults_[p].history});
  pairs_.clear();
  const int k = childrenPerGrain_;
  // Pairs within the skin, and at least within this step's window reach: a skin thinner than
  // the reach is rebuilt every step and must still hold every pair the window meets.
  const double look = skin_ + closingReach_;
  // Two levels. Grains: a dense grid of cells at least 2 r_bound + look wide over the centres'
  // bounding box, filled by a counting sort, gives every grain pair whose bounding spheres come
  // within the look (same or adjacent cells). Children, per such pair: only children of each
  // grain that reach into the other's bounding sphere are tested against each other. The
  // pairs are then sorted by (first child, second). The set is every child pair within the look
  // whatever the grid, so neither the grid nor the skin changes a result (test
  // VerletSkin.ChangesTheCostNotTheTrajectory). About 2 ms for 1000 grains of 15 children,
  // where a sorted key array of the children, searched 27 times per child, took 20-26 ms
  // (docs/performance.md). A non-finite grain (a run the guard is about to stop) goes to cell 0
  // and pairs with nothing.
  const std::size_t grainCount = position_.size();
  double h = 2.0 * boundingRadius_ + look;
  Vec3 low = Vec3::Zero(), high = Vec3::Zero();
  bool first = true;
  for (std::size_t g = 0; g < grainCount; ++g) {
    if (!position_[g].allFinite()) continue;
    low = first ? position_[g] : Vec3(low.cwiseMin(position_[g]));
    high = first ? position_[g] : Vec3(high.cwiseMax(position_[g]));
    first = false;
  }
  // A sparse world (a tall fill column) would need many empty cells: cells grow until there are
  // at most kMaxCells, which only lengthens the lists each grain scans.
  constexpr double kMaxCells = 1.0e6;
  const Vec3 extent = high - low;
  const double volumeCells = (extent.x() / h + 1.0) * (extent.y() / h + 1.0) * (extent.z() / h + 1.0);
  if (volumeCells > kMaxCells) h *= std::cbrt(volumeCells / kMaxCells);
  std::array<long, 3> dims{};
  for (std::size_t d = 0; d < 3; ++d) dims[d] = static_cast<long>(std::floor(extent[static_cast<int>(d)] / h)) + 1;
  std::vector<std::array<long, 3>> cell(grainCount);
  auto flat = [&](const std::array<long, 3>& i) { return static_cast<std::size_t>(i[0] + dims[0] * (i[1] + dims[1] * i[2])); };
  std::vector<int> cellStart(static_cast<std::size_t>(dims[0] * dims[1] * dims[2]) + 1, 0);
  for (std::size_t g = 0; g < grainCount; ++g) {
    for (std::size_t d = 0; d < 3; ++d) {
      const double t = std::floor((position_[g][static_cast<int>(d)] - low[static_cast<int>(d)]) / h);
      cell[g][d] = t >= 0.0 ? std::min(static_cast<long>(t), dims[d] - 1) : 0L;  // NaN: 0
    }
    ++cellStart[flat(cell[g]) + 1];
  }
  for (std::size_t i = 1; i < cellStart.size(); ++i) cellStart[i] += cellStart[i - 1];
  std::vector<int> inCell(grainCount);
  {
    std::vector<int> next(cellStart.begin(), cellStart.end() - 1);
    for (std::size_t g = 0; g < grainCount; ++g) inCell[static_cast<std::size_t>(next[flat(cell[g])]++)] = static_cast<int>(g);
  }
  const std::size_t kk = static_cast<std::size_t>(k);
  const double grainReach = 2.0 * boundingRadius_ + look;
  std::vector<int> nearA, nearB;
  for (std::size_t ga = 0; ga < grainCount; ++ga) {
    for (long z = std::max(cell[ga][2] - 1, 0L); z <= std::min(cell[ga][2] + 1, dims[2] - 1); ++z)
      for (long y = std::max(cell[ga][1] - 1, 0L); y <= std::min(cell[ga][1] + 1, dims[1] - 1); ++y)
        for (long x = std::max(cell[ga][0] - 1, 0L); x <= std::min(cell[ga][0] + 1, dims[0] - 1); ++x) {
          const std::size_t index = flat({x, y, z});
          for (int e = cellStart[index]; e < cellStart[index + 1]; ++e) {
            const std::size_t gb = static_cast<std::size_t>(inCell[static_cast<std::size_t>(e)]);
            if (gb <= ga || !((position_[ga] - position_[gb]).squaredNorm() < grainReach * grainReach)) continue;
            // Children of each grain within reach of the other's bounding sphere.
            nearA.clear();
            nearB.clear();
            for (std::size_t i = 0; i < kk; ++i) {
              const double toB = boundingRadius_ + childRadius_[i] + look;
              if ((childWorld_[ga * kk + i] - position_[gb]).squaredNorm() < toB * toB) nearA.push_back(static_cast<int>(i));
              if ((childWorld_[gb * kk + i] - position_[ga]).squaredNorm() < toB * toB) nearB.push_back(static_cast<int>(i));
            }
            for (int i : nearA) {
              const std::size_t a = ga * kk + static_cast<std::size_t>(i);
              for (int j : nearB) {
                const std::size_t b = gb * kk + static_cast<std::size_t>(j);
                const double reach = childRadius_[static_cast<std::size_t>(i)] + childRadius_[static_cast<std::size_t>(j)] + look;
                if ((childWorld_[a] - childWorld_[b]).squaredNorm() < reach * reach)
                  pairs_.push_back({static_cast<int>(a), static_cast<int>(b)});
              }
            }
          }
        }
  }
  // Fixed order: by first child, then second. Independent of the grid and of threads.
  std::sort(pairs_.begin(), pairs_.end(),
            [](const ChildPair& x, const ChildPair& y) { return x.a != y.a ? x.a < y.a : x.b < y.b; });
  pairResults_.assign(pairs_.size(), {});
  pairActive_.assign(pairs_.size(), 0);
  std::size_t next = 0;
  for (const History& entry : history) {
    const ChildPair& pair = entry.pair;
    while (next < pairs_.size() && (pairs_[next].a < pair.a || (pairs_[next].a == pair.a && pairs_[next].b < pair.b))) ++next;
    if (next < pairs_.size() && pairs_[next].a == pair.a && pairs_[next].b == pair.b) {
      pairActive_[next] = 1;
      pairResults_[next].history = entry.history;
    }
  }

  const std::size_t grains = position_.size();
  std::vector<int> count(grains + 1, 0);
  for (const ChildPair& p : pairs_) {
    ++count[static_cast<std::size_t>(p.a / k)];
    ++count[static_cast<std::size_t>(p.b / k)];
  }
  grainPairStart_.assign(grains + 1, 0);
  for (std::size_t g = 0; g < grains; ++g) grainPairStart_[g + 1] = grainPairStart_[g] + count[g];
  grainPairEntries_.assign(static_cast<std::size_t>(grainPairStart_[grains]), 0);
  std::vector<int> fill(grainPairStart_.begin(), grainPairStart_.end() - 1);
  for (std::size_t p = 0; p < pairs_.size(); ++p) {
    grainPairEntries_[static_cast<std::size_t>(fill[static_cast<std::size_t>(pairs_[p].a / k)]++)] =
        static_cast<int>(p << 1);
    grainPairEntries_[static_cast<std::size_t>(fill[static_cast<std::size_t>(pairs_[p].b / k)]++)] =
        static_cast<int>((p << 1) | 1);
  }
}

// The shared law on one contact whose touch is set, from the contact's history if it had one.
// Inlined into both passes (GCC kept it out of line): the contact's data stays in registers
// instead of passing through the stack, the same arithmetic, a DEM step 3.8% cheaper.
__attribute__((always_inline)) inline bool DemEngine::applyLaw(const contact::PairLaw& law, const Vec3& relative, double contacts, bool wasActive, double dt,
                         PairResult& r) const {
  contact::ContactInput in;
  in.overlap = r.touch.overlap;
  in.normal = r.touch.normal;
  in.relativeVelocity = relative;
  if (wasActive) in.previous = r.history;
  in.normalMobility = contacts * mobility_.normal;
  in.tangentialMobility = contacts * mobility_.tangential;
  const contact::ContactForce f = contact::evaluate(law, in, dt);
  if (!(f.fraction > 0.0)) return false;  // the window does not reach it: no contact, no call counted
  r.normalForce = f.normalForce;
  r.tangential = f.tangential;
  r.history = f.history;
  return true;
}

// A force evaluation in three named passes, all in the profile's `contacts` phase (the first two
// are its two parts):
//   pairPass     each candidate child pair: the contact kernel and the law, into its slot (on one
//                thread also summed onto its two grains);
//   grainPass    each grain: its pair slots summed in a fixed order, then its walls;
//   findDeepest  the deepest contact of both, for the run's overlap guard.
void DemEngine::computeForces(double dt) {
  auto start = Clock::now();
  laws_.prepare(dt);
  // The deepest pair and wall contact of each thread's chunk. With schedule(static) the chunks
  // are contiguous and in thread order, so merging them in that order with a strict ">" finds
  // the first deepest contact, as a serial scan would, for any thread count.
  deepestPair_.assign(static_cast<std::size_t>(threads_.threads()), {});
  deepestWall_.assign(static_cast<std::size_t>(threads_.threads()), {});
  const long pairCalls = pairPass(dt);
  profile_.contactParts[0].seconds += secondsSince(start);
  start = Clock::now();
  const long wallCalls = grainPass(dt);
  findDeepest();
  counters_.normalKernelCalls += pairCalls + wallCalls;
  counters_.tangentialKernelCalls +=
      (laws_.grain().tangential.none() ? 0 : pairCalls) + (laws_.wall().tangential.none() ? 0 : wallCalls);
  profile_.contactParts[1].seconds += secondsSince(start);
}

// Each child pair, into its own slot; returns the pairs the law gave a force.
long DemEngine::pairPass(double dt) {
  const int k = childrenPerGrain_;
  const long pairCount = static_cast<long>(pairs_.size());
  const double reach = closingReach_;
  std::vector<ThreadDeepest>& deepestPair = deepestPair_;
  long pairCalls = 0;
  // With one thread the pass also sums each grain's pair forces (in pair order, the order in
  // which grainPass adds a grain's slots, so the sums are the same bits); with more, grainPass
  // sums the slots, since two pairs of one grain may be on different threads.
  const int threads = threads_.threads();
  const bool serial = threads == 1;
  if (serial) {
    pairForce_.assign(position_.size(), Vec3::Zero());
    pairTorque_.assign(position_.size(), Vec3::Zero());
    pairContacts_.assign(position_.size(), 0);
  }
#pragma omp parallel for schedule(static) num_threads(threads) reduction(+ : pairCalls)
  for (long p = 0; p < pairCount; ++p) {
    const ChildPair& pair = pairs_[p];
    const bool wasActive = pairActive_[p] != 0;
    PairResult& out = pairResults_[p];
    // Most candidate pairs are beyond the window's reach: they touch only a byte, not their slot.
    if (!contact::sphereSphere(childWorld_[pair.a], worldChildRadius_[pair.a], childWorld_[pair.b],
                               worldChildRadius_[pair.b], reach, out.touch)) {
      pairActive_[p] = 0;
      continue;
    }
    const int ga = pair.a / k, gb = pair.b / k;
    const Vec3& point = out.touch.point;
    const Vec3 va = predictedVelocity_[ga] + predictedAngularVelocity_[ga].cross(point - position_[ga]);
    const Vec3 vb = predictedVelocity_[gb] + predictedAngularVelocity_[gb].cross(point - position_[gb]);
    const double contacts = std::max(contactCount_[ga], 1) + std::max(contactCount_[gb], 1);
    const bool active = applyLaw(laws_.grain(), va - vb, contacts, wasActive, dt, out);
    pairActive_[p] = active ? 1 : 0;
    pairCalls += active ? 1 : 0;
    ThreadDeepest& mine = deepestPair[static_cast<std::size_t>(omp_get_thread_num())];
    if (active && out.touch.overlap > mine.overlap) mine = {out.touch.overlap, p};
    if (serial && active) {
      // One thread: each grain's sum in pair order, as grainPass would add the slots.
      const Vec3 fa = force(out), fb(-fa);
      pairForce_[static_cast<std::size_t>(ga)] += fa;
      pairTorque_[static_cast<std::size_t>(ga)] += (point - position_[ga]).cross(fa);
      ++pairContacts_[static_cast<std::size_t>(ga)];
      pairForce_[static_cast<std::size_t>(gb)] += fb;
      pairTorque_[static_cast<std::size_t>(gb)] += (point - position_[gb]).cross(fb);
      ++pairContacts_[static_cast<std::size_t>(gb)];
    }
  }
  return pairCalls;
}

// Each grain sums its pair slots in a fixed order, then meets the walls; returns the wall
// contacts the law gave a force.
long DemEngine::grainPass(double dt) {
  const int k = childrenPerGrain_;
  const int threads = threads_.threads();
  const bool serial = threads == 1;  // pairPass has summed the pairs
  const double reach = closingReach_;
  std::vector<ThreadDeepest>& deepestWall = deepestWall_;
  long wallCalls = 0;
  const long grains = static_cast<long>(position_.size());
  const bool walls = container_.has_value();
  contact::Walls wallsNow;  // at the container's current pose
  if (walls) {
    wallsNow.radius = container_->radius;
    wallsNow.floorZ = container_->floorZ + pose_.offset;
    wallsNow.lid = container_->lidZ.has_value();
    wallsNow.lidZ = wallsNow.lid ? *container_->lidZ + pose_.offset : 0.0;
  }
  const Vec3 wallVelocity(0.0, 0.0, pose_.velocity);
#pragma omp parallel for schedule(static) num_threads(threads) reduction(+ : wallCalls)
  for (long g = 0; g < grains; ++g) {
    Vec3 f = Vec3::Zero(), t = Vec3::Zero();
    int contacts = 0;
    if (serial) {
      f = pairForce_[static_cast<std::size_t>(g)];
      t = pairTorque_[static_cast<std::size_t>(g)];
      contacts = pairContacts_[static_cast<std::size_t>(g)];
    }
    for (int e = serial ? grainPairStart_[g + 1] : grainPairStart_[g]; e < grainPairStart_[g + 1]; ++e) {
      const int entry = grainPairEntries_[e];
      if (!pairActive_[entry >> 1]) continue;
      const PairResult& r = pairResults_[entry >> 1];
      const Vec3 fg = (entry & 1) ? Vec3(-force(r)) : force(r);
      f += fg;
      t += (r.touch.point - position_[g]).cross(fg);
      ++contacts;
    }
    // A grain whose bounding sphere clears every wall by the window's reach has no wall
    // contact (most of a pile); its entries are cleared once when it leaves the walls.
    const bool near = walls && contact::nearWalls(position_[g], boundingRadius_, reach, wallsNow);
    if (!near && nearWall_[g]) {
      for (int c = 0; c < k; ++c)
        wallActive_[static_cast<std::size_t>(g * k + c)] = {0, 0, 0};
    }
    nearWall_[g] = near ? 1 : 0;
    if (near) {
      // The wall is immovable: the contact's network mobility is this grain's alone.
      const double wallContacts = std::max(contactCount_[g], 1);
      for (int c = 0; c < k; ++c) {
        const std::size_t child = static_cast<std::size_t>(g * k + c);
        const Vec3& p = childWorld_[child];
        const double radius = childRadius_[c];
        std::array<PairResult, 3>& out = wallResults_[child];
        std::array<unsigned char, 3>& active = wallActive_[child];
        // Overlap and inward normal for each wall, exactly (no faceting).
        const contact::WallOverlaps overlaps = contact::wallOverlaps(p, radius, wallsNow);
        for (int w = 0; w < 3; ++w) {
          PairResult& r = out[w];
          const bool wasActive = active[static_cast<std::size_t>(w)] != 0;
          if (!(overlaps.overlap[static_cast<std::size_t>(w)] > -reach)) {
            active[static_cast<std::size_t>(w)] = 0;
            continue;
          }
          r.touch = contact::wallTouch(p, radius, overlaps, w);
          const Vec3 relative =
              predictedVelocity_[g] + predictedAngularVelocity_[g].cross(r.touch.point - position_[g]) - wallVelocity;
          const bool touching = applyLaw(laws_.wall(), relative, wallContacts, wasActive, dt, r);
          active[static_cast<std::size_t>(w)] = touching ? 1 : 0;
          if (!touching) continue;
          ++wallCalls;
          ThreadDeepest& mine = deepestWall[static_cast<std::size_t>(omp_get_thread_num())];
          if (r.touch.overlap > mine.overlap) mine = {r.touch.overlap, static_cast<long>(child) * 3 + w};
          const Vec3 fw = force(r);
          f += fw;
          t += (r.touch.point - position_[g]).cross(fw);
          ++contacts;
        }
      }
    }
    force_[g] = f;
    torque_[g] = t;
    contactCount_[g] = contacts;
  }
  return wallCalls;
}

// The deepest contact of the last evaluation, for the run's overlap guard: pairs first, then
// walls (ties keep the first).
void DemEngine::findDeepest() {
  const int k = childrenPerGrain_;
  deepest_ = {};
  for (const ThreadDeepest& d : deepestPair_) {
    if (d.index < 0 || !(d.overlap > deepest_.overlap)) continue;
    const ChildPair& pair = pairs_[static_cast<std::size_t>(d.index)];
    deepest_ = {d.overlap, pair.a / k, pair.b / k, pair.a % k, pair.b % k};
  }
  static constexpr int kWall[3] = {kCylinderWall, kFloor, kLid};
  for (const ThreadDeepest& d : deepestWall_) {
    if (d.index < 0 || !(d.overlap > deepest_.overlap)) continue;
    const int child = static_cast<int>(d.index / 3);
    deepest_ = {d.overlap, child / k, kWall[d.index % 3], child % k, -1};
  }
}

ContactRecord DemEngine::toRecord(const PairResult& r, int grainA, int childA, int grainB, int childB) {
  ContactRecord c;
  c.grainA = grainA;
  c.childA = childA;
  c.grainB = grainB;
  c.childB = childB;
  c.overlap = r.touch.overlap;
  c.normal = r.touch.normal;
  c.point = r.touch.point;
  c.normalForce = r.normalForce;
  c.tangentialForce = r.tangential;
  return c;
}

void DemEngine::forEachContact(const std::function<void(const ContactRecord&)>& visit) const {
  const int k = childrenPerGrain_;
  for (std::size_t p = 0; p < pairs_.size(); ++p) {
    // A pair the window reached before the spheres meet has a force but no overlap: not a contact.
    if (!pairActive_[p] || !(pairResults_[p].touch.overlap > 0.0)) continue;
    const PairResult& r = pairResults_[p];
    visit(toRecord(r, pairs_[p].a / k, pairs_[p].a % k, pairs_[p].b / k, pairs_[p].b % k));
  }
  if (!container_) return;
  static constexpr int kWall[3] = {kCylinderWall, kFloor, kLid};
  for (std::size_t child = 0; child < wallResults_.size(); ++child) {
    if (!nearWall_[child / static_cast<std::size_t>(k)]) continue;
    for (int w = 0; w < 3; ++w) {
      const PairResult& r = wallResults_[child][w];
      if (!wallActive_[child][w] || !(r.touch.overlap > 0.0)) continue;
      visit(toRecord(r, static_cast<int>(child) / k, static_cast<int>(child) % k, kWall[w], -1));
    }
  }
}

}  // namespace interlock::engine
