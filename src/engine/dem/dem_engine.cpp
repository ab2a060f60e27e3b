#include "engine/dem/dem_engine.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include <omp.h>

namespace interlock::engine {
namespace {

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Cell key of a point for a grid of spacing h: three 21-bit signed coordinates.
std::uint64_t cellKey(long ix, long iy, long iz) {
  constexpr long kOffset = 1L << 20;
  constexpr std::uint64_t kMask = (1ULL << 21) - 1;
  return ((static_cast<std::uint64_t>(ix + kOffset) & kMask) << 42) |
         ((static_cast<std::uint64_t>(iy + kOffset) & kMask) << 21) |
         (static_cast<std::uint64_t>(iz + kOffset) & kMask);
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
    maxChildRadius_ = std::max(maxChildRadius_, shape.childRadii[c]);
    boundingRadius_ = std::max(boundingRadius_, shape.childCenters[c].norm() + shape.childRadii[c]);
  }
  skin_ = spec.verletSkin * *std::min_element(childRadius_.begin(), childRadius_.end());
  if (!(skin_ > 0.0)) throw std::invalid_argument("dem: the Verlet skin must be positive");

  grainLaw_ = contact::makePairLaw(0.5 * mass_, spec.law);
  wallLaw_ = contact::makePairLaw(mass_, spec.law);
  friction_ = spec.friction;
  container_ = spec.container;
  if (container_) counters_.wallObjects = container_->lidZ ? 3 : 2;
  if (spec.gravity) {
    gravity_ = *spec.gravity;
    counters_.gravity = true;
  }
  threads_ = std::max(1, spec.threads);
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
  worldChildRadius_.resize(childWorld_.size());
  for (std::size_t c = 0; c < childWorld_.size(); ++c)
    worldChildRadius_[c] = childRadius_[c % static_cast<std::size_t>(childrenPerGrain_)];
  nearWall_.assign(n, 0);
  updateChildPositions();
  rebuildNeighbourList();
  computeForces();
}

// Layout per grain: x(3) q(4: w x y z) v(3) L(3) F(3) T(3) = 19 doubles, then time and pose.
std::vector<double> DemEngine::saveState() const {
  std::vector<double> out;
  out.reserve(position_.size() * 19 + 3);
  for (std::size_t i = 0; i < position_.size(); ++i) {
    const Quat& q = orientation_[i];
    for (double v : {position_[i].x(), position_[i].y(), position_[i].z(), q.w(), q.x(), q.y(), q.z(),
                     velocity_[i].x(), velocity_[i].y(), velocity_[i].z(), angularMomentum_[i].x(),
                     angularMomentum_[i].y(), angularMomentum_[i].z(), force_[i].x(), force_[i].y(), force_[i].z(),
                     torque_[i].x(), torque_[i].y(), torque_[i].z()})
      out.push_back(v);
  }
  out.push_back(time_);
  out.push_back(pose_.offset);
  out.push_back(pose_.velocity);
  return out;
}

void DemEngine::restoreState(const std::vector<double>& state) {
  const std::size_t n = position_.size();
  if (state.size() != n * 19 + 3) throw std::invalid_argument("dem: checkpoint does not match this world");
  for (std::size_t i = 0; i < n; ++i) {
    const double* s = &state[i * 19];
    position_[i] = Vec3(s[0], s[1], s[2]);
    orientation_[i] = Quat(s[3], s[4], s[5], s[6]);
    velocity_[i] = Vec3(s[7], s[8], s[9]);
    angularMomentum_[i] = Vec3(s[10], s[11], s[12]);
    force_[i] = Vec3(s[13], s[14], s[15]);
    torque_[i] = Vec3(s[16], s[17], s[18]);
    refreshAngularVelocity(i);
  }
  time_ = state[n * 19];
  pose_ = {state[n * 19 + 1], state[n * 19 + 2]};
  predictedVelocity_ = velocity_;
  predictedAngularVelocity_ = angularVelocity_;
  updateChildPositions();
  rebuildNeighbourList();
  // Contact records of this state, without touching the forces the next step starts from.
  const std::vector<Vec3> force = force_, torque = torque_;
  computeForces();
  force_ = force;
  torque_ = torque;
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
  // DLM splitting of the free rotor about the principal axes: x(h/2) y(h/2) z(h) y(h/2) x(h/2).
  Quat& q = orientation_[i];
  if (isotropic_) {
    // Isotropic inertia: ω = L/I is constant and the free rotor is an exact rotation about it.
    const Vec3 omega = angularMomentum_[i] * isotropicInverseInertia_;
    const double angle = omega.norm() * dt;
    if (angle > 0.0) q = (Quat(Eigen::AngleAxisd(angle, omega / omega.norm())) * q).normalized();
    return;
  }
  Vec3 lb = q.conjugate() * angularMomentum_[i];
  static constexpr int kAxis[5] = {0, 1, 2, 1, 0};
  static constexpr double kShare[5] = {0.5, 0.5, 1.0, 0.5, 0.5};
  for (int s = 0; s < 5; ++s) {
    const int k = kAxis[s];
    const double angle = kShare[s] * dt * lb[k] / principalInertia_[k];
    if (angle == 0.0) continue;
    const Eigen::AngleAxisd rotation(angle, Vec3::Unit(k));
    q = q * Quat(rotation);
    lb = rotation.inverse() * lb;
  }
  q.normalize();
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

void DemEngine::step(double dt) {
  auto start = Clock::now();
  time_ += dt;
  if (drive_) pose_ = drive_(time_);
  // Kick, drift, rotate, place the children, extrapolate the velocities: all per grain, in one
  // parallel region (short regions cost more in fork/join than they compute). The same loop
  // finds the largest child displacement since the neighbour list was built.
  const long n = static_cast<long>(position_.size());
  const std::size_t k = static_cast<std::size_t>(childrenPerGrain_);
  double moved2 = 0.0;
#pragma omp parallel for schedule(static) num_threads(threads_) reduction(max : moved2)
  for (long g = 0; g < n; ++g) {
    const std::size_t i = static_cast<std::size_t>(g);
    kick(i, 0.5 * dt);
    position_[i] += velocity_[i] * dt;
    rotateFreely(i, dt);
    refreshAngularVelocity(i);
    placeChildren(i);
    predictVelocity(i, 0.5 * dt);
    for (std::size_t c = i * k; c < (i + 1) * k; ++c) moved2 = std::max(moved2, (childWorld_[c] - childAtBuild_[c]).squaredNorm());
  }
  profile_.integration += secondsSince(start);

  if (moved2 > 0.25 * skin_ * skin_) {
    start = Clock::now();
    rebuildNeighbourList();
    profile_.broadphase += secondsSince(start);
  }
  computeForces();

  start = Clock::now();
#pragma omp parallel for schedule(static) num_threads(threads_)
  for (long g = 0; g < n; ++g) {
    kick(static_cast<std::size_t>(g), 0.5 * dt);
    refreshAngularVelocity(static_cast<std::size_t>(g));
  }
  profile_.integration += secondsSince(start);
  ++counters_.steps;
}

void DemEngine::updateChildPositions() {
  const long n = static_cast<long>(position_.size());
#pragma omp parallel for schedule(static) num_threads(threads_)
  for (long i = 0; i < n; ++i) placeChildren(static_cast<std::size_t>(i));
}

void DemEngine::rebuildNeighbourList() {
  ++counters_.neighbourRebuilds;
  childAtBuild_ = childWorld_;
  pairs_.clear();
  const int k = childrenPerGrain_;
  const std::size_t children = childWorld_.size();
  const double h = 2.0 * maxChildRadius_ + skin_;
  std::vector<std::pair<std::uint64_t, int>> keyed(children);
  std::vector<std::array<long, 3>> cell(children);
  for (std::size_t c = 0; c < children; ++c) {
    for (int d = 0; d < 3; ++d) cell[c][d] = static_cast<long>(std::floor(childWorld_[c][d] / h));
    keyed[c] = {cellKey(cell[c][0], cell[c][1], cell[c][2]), static_cast<int>(c)};
  }
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t c = 0; c < children; ++c) {
    const int grainC = static_cast<int>(c) / k;
    for (long dx = -1; dx <= 1; ++dx)
      for (long dy = -1; dy <= 1; ++dy)
        for (long dz = -1; dz <= 1; ++dz) {
          const std::uint64_t key = cellKey(cell[c][0] + dx, cell[c][1] + dy, cell[c][2] + dz);
          auto it = std::lower_bound(keyed.begin(), keyed.end(), std::pair<std::uint64_t, int>{key, -1});
          for (; it != keyed.end() && it->first == key; ++it) {
            const int other = it->second;
            if (other <= static_cast<int>(c) || other / k == grainC) continue;
            const double reach = childRadius_[c % k] + childRadius_[other % k] + skin_;
            if ((childWorld_[c] - childWorld_[other]).squaredNorm() < reach * reach)
              pairs_.push_back({static_cast<int>(c), other});
          }
        }
  }
  // Fixed order: by first child, then second. Independent of the grid and of threads.
  std::sort(pairs_.begin(), pairs_.end(),
            [](const ChildPair& x, const ChildPair& y) { return x.a != y.a ? x.a < y.a : x.b < y.b; });
  pairResults_.assign(pairs_.size(), {});
  pairActive_.assign(pairs_.size(), 0);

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

// The shared law on one contact whose overlap, normal and point are set: F_n, then F_t only
// if the scene has friction (otherwise the tangential kernel is never called).
void DemEngine::applyLaw(const contact::PairLaw& law, const Vec3& relative, PairResult& r, long& normalCalls,
                         long& tangentialCalls) const {
  r.normalForce = contact::normalForce(law, r.overlap, relative.dot(r.normal));
  ++normalCalls;
  r.force = r.normalForce * r.normal;
  if (friction_) {
    r.tangential = contact::tangentialForce(law, r.normalForce, relative, r.normal);
    r.force += r.tangential;
    ++tangentialCalls;
  }
}

void DemEngine::computeForces() {
  auto start = Clock::now();
  const int k = childrenPerGrain_;
  const long pairCount = static_cast<long>(pairs_.size());
  long tangentialCalls = 0, normalCalls = 0;

  // The deepest pair and wall contact of each thread's chunk. With schedule(static) the chunks
  // are contiguous and in thread order, so merging them in that order with a strict ">" finds
  // the first deepest contact, as a serial scan would, for any thread count.
  std::vector<ThreadDeepest>& deepestPair = deepestPair_;
  std::vector<ThreadDeepest>& deepestWall = deepestWall_;
  deepestPair.assign(static_cast<std::size_t>(threads_), {});
  deepestWall.assign(static_cast<std::size_t>(threads_), {});

  // Pass 1: each child pair, into its own slot.
#pragma omp parallel for schedule(static) num_threads(threads_) reduction(+ : normalCalls, tangentialCalls)
  for (long p = 0; p < pairCount; ++p) {
    const ChildPair& pair = pairs_[p];
    const Vec3 d = childWorld_[pair.a] - childWorld_[pair.b];
    const double ra = worldChildRadius_[pair.a], rb = worldChildRadius_[pair.b];
    const double dist2 = d.squaredNorm();
    // Most candidate pairs are apart: they touch only a byte, not their result slot.
    if (dist2 >= (ra + rb) * (ra + rb)) {
      pairActive_[p] = 0;
      continue;
    }
    pairActive_[p] = 1;
    PairResult& out = pairResults_[p];
    const double dist = std::sqrt(dist2);
    const int ga = pair.a / k, gb = pair.b / k;
    out.overlap = ra + rb - dist;
    ThreadDeepest& mine = deepestPair[static_cast<std::size_t>(omp_get_thread_num())];
    if (out.overlap > mine.overlap) mine = {out.overlap, p};
    out.normal = d / dist;
    out.point = childWorld_[pair.b] + out.normal * (rb - 0.5 * out.overlap);
    const Vec3 va = predictedVelocity_[ga] + predictedAngularVelocity_[ga].cross(out.point - position_[ga]);
    const Vec3 vb = predictedVelocity_[gb] + predictedAngularVelocity_[gb].cross(out.point - position_[gb]);
    applyLaw(grainLaw_, va - vb, out, normalCalls, tangentialCalls);
  }
  profile_.narrowphase += secondsSince(start);
  start = Clock::now();

  // Pass 2: each grain sums its pair slots in a fixed order, then meets the walls.
  const long grains = static_cast<long>(position_.size());
  const bool walls = container_.has_value();
  const double cylinderRadius = walls ? container_->radius : 0.0;
  const double floorZ = walls ? container_->floorZ + pose_.offset : 0.0;
  const bool lid = walls && container_->lidZ.has_value();
  const double lidZ = lid ? *container_->lidZ + pose_.offset : 0.0;
  const Vec3 wallVelocity(0.0, 0.0, pose_.velocity);
#pragma omp parallel for schedule(static) num_threads(threads_) reduction(+ : normalCalls, tangentialCalls)
  for (long g = 0; g < grains; ++g) {
    Vec3 f = Vec3::Zero(), t = Vec3::Zero();
    for (int e = grainPairStart_[g]; e < grainPairStart_[g + 1]; ++e) {
      const int entry = grainPairEntries_[e];
      if (!pairActive_[entry >> 1]) continue;
      const PairResult& r = pairResults_[entry >> 1];
      const Vec3 fg = (entry & 1) ? Vec3(-r.force) : r.force;
      f += fg;
      t += (r.point - position_[g]).cross(fg);
    }
    // A grain whose bounding sphere clears every wall has no wall contact (most of a pile).
    const double rhoGrain = std::hypot(position_[g].x(), position_[g].y());
    const bool near = walls && (rhoGrain + boundingRadius_ > cylinderRadius || position_[g].z() - boundingRadius_ < floorZ ||
                                (lid && position_[g].z() + boundingRadius_ > lidZ));
    nearWall_[g] = near ? 1 : 0;
    if (near) {
      for (int c = 0; c < k; ++c) {
        const std::size_t child = static_cast<std::size_t>(g * k + c);
        const Vec3& p = childWorld_[child];
        const double radius = childRadius_[c];
        std::array<PairResult, 3>& out = wallResults_[child];
        // Overlap and inward normal for each wall, exactly (no faceting).
        const double rho = std::sqrt(p.x() * p.x() + p.y() * p.y());
        const double overlaps[3] = {rho + radius - cylinderRadius, floorZ - (p.z() - radius),
                                    lid ? p.z() + radius - lidZ : -1.0};
        for (int w = 0; w < 3; ++w) {
          PairResult& r = out[w];
          if (!(overlaps[w] > 0.0)) {
            r.active = false;
            continue;
          }
          r.active = true;
          r.overlap = overlaps[w];
          if (w == 0) {
            r.normal = rho > 0.0 ? Vec3(-p.x() / rho, -p.y() / rho, 0.0) : Vec3::UnitX();
          } else {
            r.normal = Vec3(0.0, 0.0, w == 1 ? 1.0 : -1.0);
          }
          r.point = p - r.normal * (radius - 0.5 * r.overlap);
          const Vec3 relative =
              predictedVelocity_[g] + predictedAngularVelocity_[g].cross(r.point - position_[g]) - wallVelocity;
          applyLaw(wallLaw_, relative, r, normalCalls, tangentialCalls);
          ThreadDeepest& mine = deepestWall[static_cast<std::size_t>(omp_get_thread_num())];
          if (r.overlap > mine.overlap) mine = {r.overlap, static_cast<long>(child) * 3 + w};
          f += r.force;
          t += (r.point - position_[g]).cross(r.force);
        }
      }
    }
    force_[g] = f;
    torque_[g] = t;
  }
  // The deepest contact, for the run's overlap guard: pairs first, then walls (ties keep the first).
  deepest_ = {};
  for (const ThreadDeepest& d : deepestPair) {
    if (d.index < 0 || !(d.overlap > deepest_.overlap)) continue;
    const ChildPair& pair = pairs_[static_cast<std::size_t>(d.index)];
    deepest_ = {d.overlap, pair.a / k, pair.b / k, pair.a % k, pair.b % k};
  }
  static constexpr int kWall[3] = {kCylinderWall, kFloor, kLid};
  for (const ThreadDeepest& d : deepestWall) {
    if (d.index < 0 || !(d.overlap > deepest_.overlap)) continue;
    const int child = static_cast<int>(d.index / 3);
    deepest_ = {d.overlap, child / k, kWall[d.index % 3], child % k, -1};
  }
  counters_.normalKernelCalls += normalCalls;
  counters_.tangentialKernelCalls += tangentialCalls;
  profile_.forces += secondsSince(start);
}

ContactRecord DemEngine::toRecord(const PairResult& r, int grainA, int childA, int grainB, int childB) {
  ContactRecord c;
  c.grainA = grainA;
  c.childA = childA;
  c.grainB = grainB;
  c.childB = childB;
  c.overlap = r.overlap;
  c.normal = r.normal;
  c.point = r.point;
  c.normalForce = r.normalForce;
  c.tangentialForce = r.tangential;
  return c;
}

void DemEngine::forEachContact(const std::function<void(const ContactRecord&)>& visit) const {
  const int k = childrenPerGrain_;
  for (std::size_t p = 0; p < pairs_.size(); ++p) {
    if (!pairActive_[p]) continue;
    const PairResult& r = pairResults_[p];
    visit(toRecord(r, pairs_[p].a / k, pairs_[p].a % k, pairs_[p].b / k, pairs_[p].b % k));
  }
  if (!container_) return;
  static constexpr int kWall[3] = {kCylinderWall, kFloor, kLid};
  for (std::size_t child = 0; child < wallResults_.size(); ++child) {
    if (!nearWall_[child / static_cast<std::size_t>(k)]) continue;
    for (int w = 0; w < 3; ++w) {
      const PairResult& r = wallResults_[child][w];
      if (!r.active) continue;
      visit(toRecord(r, static_cast<int>(child) / k, static_cast<int>(child) % k, kWall[w], -1));
    }
  }
}

}  // namespace interlock::engine
