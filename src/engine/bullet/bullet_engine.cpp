#include "engine/bullet/bullet_engine.hpp"

#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/NarrowPhaseCollision/btPersistentManifold.h>
#include <LinearMath/btPoolAllocator.h>
#include <btBulletDynamicsCommon.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <map>
#include <stdexcept>

#include "engine/bullet/clump_algorithms.hpp"
#include "engine/bullet/container_shape.hpp"

namespace interlock::engine::bullet {
namespace {

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

btVector3 toBt(const Vec3& v) { return btVector3(v.x(), v.y(), v.z()); }
Vec3 fromBt(const btVector3& v) { return Vec3(v.x(), v.y(), v.z()); }
btQuaternion toBt(const Quat& q) { return btQuaternion(q.x(), q.y(), q.z(), q.w()); }
Quat fromBt(const btQuaternion& q) { return Quat(q.w(), q.x(), q.y(), q.z()); }

constexpr int kContainerIndex = -1;  // user index of the container body

// Grain pairs by (A, B, child A, child B), wall contacts after them: one 64-bit key
// (grains < 2^24, children < 2^7, walls −1..−3 mapped above every grain).
std::uint64_t canonicalKey(const ContactRecord& c) {
  const bool wall = c.grainB < 0;
  const std::uint64_t b = wall ? static_cast<std::uint64_t>((1 << 24) - 4 - c.grainB) : static_cast<std::uint64_t>(c.grainB);
  const std::uint64_t childB = wall ? 0 : static_cast<std::uint64_t>(c.childB);
  return (static_cast<std::uint64_t>(wall) << 63) | (static_cast<std::uint64_t>(c.grainA) << 38) | (b << 14) |
         (static_cast<std::uint64_t>(c.childA) << 7) | childB;
}

}  // namespace

/// Bullet's world with the hooks the engine needs: forces where manifolds are fresh, timed
/// phases, the rotation integrated by the DEM's free-rotor code, and every per-body pass on the
/// step's threads, each thread on its own block of grains (BulletEngine::grainBlock), so that a
/// grain's body, children and contacts stay on one core from step to step.
class World final : public btDiscreteDynamicsWorld {
 public:
  World(btDispatcher* d, btBroadphaseInterface* b, btConstraintSolver* s, btCollisionConfiguration* c,
        BulletEngine& owner, StepProfile& profile, ChildCache& cache)
      : btDiscreteDynamicsWorld(d, b, s, c), owner_(owner), profile_(profile), cache_(cache) {}

  /// The grains' bodies in grain order, and the container's (or null): set by the engine.
  std::vector<btRigidBody*> grains;
  btRigidBody* container = nullptr;

  // Collision detection at the current positions: Bullet's broadphase (the boxes computed on
  // the threads, the tree updated on one), algorithms for new pairs, the child cache, and the
  // engine's pass over every algorithm, which also turns their manifold points into contacts.
  void performDiscreteCollisionDetection() override {
    auto start = Clock::now();
    updateAabbs();
    computeOverlappingPairs();
    static_cast<ClumpDispatcher*>(getDispatcher())->createAlgorithms(getBroadphase()->getOverlappingPairCache());
    profile_.broadphase += secondsSince(start);
    start = Clock::now();
    fillChildCache();
    owner_.processPairs(getDispatchInfo());
    profile_.contactParts[0].seconds += secondsSince(start);
  }

  // btCollisionWorld::updateAabbs and updateSingleAabb, with the grains' boxes (their bounding
  // spheres, ClumpShape::getAabb) computed on the threads; the broadphase's tree, which is not
  // thread safe, takes them on one, in the same order. Continuous detection is off (the
  // constructor), so a box is that of the current transform only.
  void updateAabbs() override {
    const btVector3 threshold(gContactBreakingThreshold, gContactBreakingThreshold, gContactBreakingThreshold);
    const long n = static_cast<long>(grains.size());
    boxes_.resize(grains.size());
    owner_.team().forEach(owner_.stepThreads(), [&](int thread, int threads) {
      const auto [begin, end] = owner_.grainBlock(thread, threads);
      for (std::size_t g = begin; g < end; ++g) {
        btVector3 lo, hi;
        grains[g]->getCollisionShape()->getAabb(grains[g]->getWorldTransform(), lo, hi);
        boxes_[g] = {lo - threshold, hi + threshold};
      }
    });
    if (container) updateSingleAabb(container);
    btBroadphaseInterface* broadphase = getBroadphase();
    for (long g = 0; g < n; ++g) {
      const auto& [lo, hi] = boxes_[static_cast<std::size_t>(g)];
      btRigidBody* body = grains[static_cast<std::size_t>(g)];
      if ((hi - lo).length2() < btScalar(1e12)) {
        broadphase->setAabb(body->getBroadphaseHandle(), lo, hi, getDispatcher());
      } else {
        body->setActivationState(DISABLE_SIMULATION);  // as Bullet does; the run's overlap guard stops it
      }
    }
  }

 protected:
  // One step of only what the scene uses. Bullet's own internalSingleStepSimulation would also
  // predict transforms for CCD (predictUnconstraintMotion), build simulation islands, run the
  // constraint solver and update the activation states, none of which acts here: every body has
  // CF_NO_CONTACT_RESPONSE and DISABLE_DEACTIVATION, no damping, no CCD, and no constraint
  // exists. What is left (stepSimulation still saves the kinematic state, applies gravity and
  // clears the forces around it): the kinematics the law sees, collision detection at this step's
  // positions, the contact law on its manifolds, the velocity kick the solver would give, and the
  // transforms.
  void internalSingleStepSimulation(btScalar timeStep) override {
    btDispatcherInfo& dispatchInfo = getDispatchInfo();
    dispatchInfo.m_timeStep = timeStep;
    dispatchInfo.m_stepCount = 0;
    auto start = Clock::now();
    owner_.contactKinematics(timeStep, /*extrapolate=*/true);
    profile_.contactParts[1].seconds += secondsSince(start);
    performDiscreteCollisionDetection();
    start = Clock::now();
    owner_.applyContactForces(timeStep);
    profile_.contactParts[1].seconds += secondsSince(start);
    start = Clock::now();
    kickVelocities(timeStep);
    profile_.integration += secondsSince(start);
    integrateTransforms(timeStep);
  }

  // Bullet's stepSimulation passes over every body, here over the grains on the threads: only
  // the container is kinematic (saveKinematicState), a grain's gravity and its cleared forces
  // are Bullet's own btRigidBody calls, and no grain has a motion state to synchronize.
  void saveKinematicState(btScalar timeStep) override {
    if (container) container->saveKinematicState(timeStep);
  }
  void applyGravity() override {
    forEachGrain([](btRigidBody* body) { body->applyGravity(); });
  }
  void clearForces() override {
    forEachGrain([](btRigidBody* body) { body->clearForces(); });
    if (container) container->clearForces();
  }
  void synchronizeMotionStates() override {}

  // v += F/m dt and ω += I⁻¹T dt for every grain, with gravity in F (applyGravity): the
  // expressions of btSequentialImpulseConstraintSolver::initSolverBody and writeBackBodies
  // (and writebackVelocity's zero delta), so that the bits are those its solver gave.
  void kickVelocities(btScalar timeStep) {
    const btVector3 zero(0, 0, 0);
    forEachGrain([&](btRigidBody* body) {
      if (!body->getInvMass()) return;
      const btVector3 linear = body->getTotalForce() * body->getInvMass() * timeStep;
      const btVector3 angular = body->getTotalTorque() * body->getInvInertiaTensorWorld() * timeStep;
      body->setLinearVelocity((body->getLinearVelocity() + zero) + linear);
      body->setAngularVelocity((body->getAngularVelocity() + zero) + angular);
    });
  }

  // Bullet's own update (x += v dt, rotation by the exponential map of ω dt, an implicit
  // gyroscopic step whose determinant test uses an absolute epsilon and so vanishes for
  // centimetre grains, docs/bullet.md) is first order for anisotropic bodies. Here x += v dt as in Bullet, and the
  // orientation is rotated by engine::rotateFreely with the angular momentum L = I(q) ω that
  // kickVelocities has just kicked; ω is then I(q')⁻¹ L. The body frame of every grain is its
  // principal frame (the compound was built so), the container is kinematic and moved by the
  // engine, not here.
  void integrateTransforms(btScalar timeStep) override {
    auto start = Clock::now();
    forEachGrain([&](btRigidBody* body) {
      const btTransform& t = body->getWorldTransform();
      const btVector3 local = body->getLocalInertia();
      const Vec3 moments(local.x(), local.y(), local.z());
      const Quat q0 = fromBt(t.getRotation());
      const Vec3 angularMomentum = q0 * (moments.cwiseProduct(q0.conjugate() * fromBt(body->getAngularVelocity())));
      const bool isotropic = moments.maxCoeff() - moments.minCoeff() <= 1e-9 * moments.maxCoeff();
      const Quat q = rotateFreely(q0, angularMomentum, moments, isotropic, timeStep);
      body->proceedToTransform(btTransform(toBt(q), t.getOrigin() + body->getLinearVelocity() * timeStep));
      // Isotropic: ω = L/I is unchanged by the free rotation (and not round-tripped through L).
      if (!isotropic) body->setAngularVelocity(toBt(q * (q.conjugate() * angularMomentum).cwiseQuotient(moments)));
    });
    profile_.integration += secondsSince(start);
  }

 private:
  // `visit` on every grain's body, each thread on its block of grains.
  template <class Visit>
  void forEachGrain(Visit&& visit) {
    owner_.team().forEach(owner_.stepThreads(), [&](int thread, int threads) {
      const auto [begin, end] = owner_.grainBlock(thread, threads);
      for (std::size_t g = begin; g < end; ++g) visit(grains[g]);
    });
  }

  // Child centres of every grain at the current positions, for the clump algorithms.
  void fillChildCache() {
    const int k = cache_.childrenPerGrain;
    owner_.team().forEach(owner_.stepThreads(), [&](int thread, int threads) {
      const auto [begin, end] = owner_.grainBlock(thread, threads);
      for (std::size_t g = begin; g < end; ++g) {
        const auto* compound = static_cast<const btCompoundShape*>(grains[g]->getCollisionShape());
        const btTransform& t = grains[g]->getWorldTransform();
        btVector3* out = &cache_.centres[g * static_cast<std::size_t>(k)];
        for (int c = 0; c < k; ++c) out[c] = t * compound->getChildTransform(c).getOrigin();
        cache_.track(static_cast<int>(g), t);
      }
    });
  }

  BulletEngine& owner_;
  StepProfile& profile_;
  ChildCache& cache_;
  std::vector<std::pair<btVector3, btVector3>> boxes_;  // per grain: its broadphase box this step
};

struct Infrastructure {
  btDefaultCollisionConfiguration configuration;
  ClumpDispatcher dispatcher{&configuration};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  SphereClumpPairAlgorithm::CreateFunc pairCreate;
  SphereClumpContainerAlgorithm::CreateFunc containerCreate;
  ChildCache childCache;
  std::unique_ptr<World> world;
};

BulletEngine::BulletEngine(const WorldSpec& spec) {
  // Scale: Bullet's defaults assume metre-sized bodies. These globals inflate every AABB by an
  // absolute amount (0.02 m and 0.05 m), several grain diameters here (docs/bullet.md).
  gContactBreakingThreshold = 1e-4;
  gDbvtMargin = 1e-4;

  const geometry::GrainShape& shape = spec.shape;
  mass_ = spec.density * shape.volume;
  threads_ = ThreadChoice(spec.threads, spec.adaptiveThreads);
  if (!(mass_ > 0.0)) throw std::invalid_argument("bullet: grain mass must be positive (density, volume)");
  infra_ = std::make_unique<Infrastructure>();
  // Grain pairs and grain-container pairs go to our algorithms (clump_algorithms.hpp); they
  // must be registered before any body is added.
  infra_->dispatcher.registerCollisionCreateFunc(COMPOUND_SHAPE_PROXYTYPE, COMPOUND_SHAPE_PROXYTYPE, &infra_->pairCreate);
  infra_->dispatcher.registerCollisionCreateFunc(COMPOUND_SHAPE_PROXYTYPE, kContainerShapeType, &infra_->containerCreate);
  infra_->dispatcher.registerCollisionCreateFunc(kContainerShapeType, COMPOUND_SHAPE_PROXYTYPE, &infra_->containerCreate);
  infra_->pairCreate.cache = &infra_->childCache;
  infra_->containerCreate.cache = &infra_->childCache;
  infra_->world = std::make_unique<World>(&infra_->dispatcher, &infra_->broadphase, &infra_->solver,
                                          &infra_->configuration, *this, profile_, infra_->childCache);
  infra_->world->setGravity(btVector3(0, 0, 0));  // Bullet's default is (0, -10, 0)
  // No continuous collision detection. With it on (Bullet's default) updateSingleAabb computes
  // each body's box a second time, at its interpolation transform, for the swept volume CCD
  // needs; our step sets that transform to the new one (proceedToTransform in
  // integrateTransforms), so the second box is the first and only costs time (15% of the AABB
  // update; same pairs, same bits).
  infra_->world->getDispatchInfo().m_useContinuous = false;
  if (spec.gravity) {
    gravity_ = *spec.gravity;
    infra_->world->setGravity(toBt(gravity_));
    counters_.gravity = true;
  }

  // Mass and inertia from the geometry module, in the principal frame; never
  // calculatePrincipalAxisTransform, which sums the overlapping spheres.
  const PrincipalFrame frame = principalFrame(shape, mass_);
  const Eigen::Matrix3d axes = frame.axes;
  principalInertia_ = frame.moments;
  principalToBody_ = Quat(axes);
  grainShape_ = std::make_unique<ClumpShape>(static_cast<int>(shape.childCenters.size()), infra_->childCache);
  std::map<double, btSphereShape*> byRadius;  // one shape per distinct radius, shared by all grains
  for (std::size_t c = 0; c < shape.childCenters.size(); ++c) {
    const double r = shape.childRadii[c];
    if (!byRadius.count(r)) {
      childShapes_.push_back(std::make_unique<btSphereShape>(r));
      byRadius[r] = childShapes_.back().get();
    }
    btTransform local;
    local.setIdentity();
    local.setOrigin(toBt(axes.transpose() * shape.childCenters[c]));
    grainShape_->addChildShape(local, byRadius[r]);
    childRadius_.push_back(r);
  }
  ChildCache& cache = infra_->childCache;
  cache.childrenPerGrain = static_cast<int>(shape.childCenters.size());
  cache.radii = childRadius_;
  cache.boundingRadius = shape.boundingRadius;
  cache.skin = spec.verletSkin * *std::min_element(childRadius_.begin(), childRadius_.end());
  cache.centres.assign(spec.grains.size() * shape.childCenters.size(), btVector3(0, 0, 0));
  cache.reference.assign(spec.grains.size(), btTransform::getIdentity());
  cache.moved.assign(spec.grains.size(), 0.0);
  cache.epoch.assign(spec.grains.size(), 0);
  cache.byGrain.assign(spec.grains.size(), {});
  // The dispatcher's pool gives every algorithm one fixed block (the size of Bullet's largest own
  // algorithm) and, in a release build, does not check the size asked for.
  const int block = infra_->configuration.getCollisionAlgorithmPool()->getElementSize();
  if (static_cast<int>(std::max(sizeof(SphereClumpPairAlgorithm), sizeof(SphereClumpContainerAlgorithm))) > block)
    throw std::logic_error("bullet: a clump algorithm is larger than the dispatcher's pool block");

  mobility_ = contact::bodyMobility(mass_, principalInertia_.minCoeff(), shape.maxChildOffset, shape.boundingRadius, spec.law);
  laws_ = contact::StepLaws(mass_, mobility_.normal, spec.law);

  if (spec.container) {
    containerShape_ = std::make_unique<ContainerShape>(spec.container->radius, spec.container->floorZ,
                                                       spec.container->lidZ);
    btTransform identity;
    identity.setIdentity();
    containerMotion_ = std::make_unique<btDefaultMotionState>(identity);
    btRigidBody::btRigidBodyConstructionInfo info(0.0, containerMotion_.get(), containerShape_.get());
    containerBody_ = std::make_unique<btRigidBody>(info);
    containerBody_->setCollisionFlags(containerBody_->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT |
                                      btCollisionObject::CF_NO_CONTACT_RESPONSE);
    containerBody_->setActivationState(DISABLE_DEACTIVATION);
    containerBody_->setUserIndex(kContainerIndex);
    infra_->world->addRigidBody(containerBody_.get());
    counters_.wallObjects = spec.container->lidZ ? 3 : 2;
  }

  for (std::size_t i = 0; i < spec.grains.size(); ++i) {
    btRigidBody::btRigidBodyConstructionInfo info(mass_, nullptr, grainShape_.get(), toBt(principalInertia_));
    auto body = std::make_unique<btRigidBody>(info);
    body->setCollisionFlags(body->getCollisionFlags() | btCollisionObject::CF_NO_CONTACT_RESPONSE);
    body->setActivationState(DISABLE_DEACTIVATION);  // Bullet's sleeping would freeze slow grains
    body->setSleepingThresholds(0, 0);
    body->setDamping(0, 0);
    body->setFlags(0);  // no gyroscopic term: the free rotation is ours (World::integrateTransforms)
    body->setUserIndex(static_cast<int>(i));
    infra_->world->addRigidBody(body.get());
    infra_->world->grains.push_back(body.get());
    bodies_.push_back(std::move(body));
  }
  infra_->world->container = containerBody_.get();
  setGrains(spec.grains);
}

BulletEngine::~BulletEngine() {
  if (!infra_) return;
  for (auto& b : bodies_) infra_->world->removeRigidBody(b.get());
  if (containerBody_) infra_->world->removeRigidBody(containerBody_.get());
  infra_->world.reset();
}

GrainState BulletEngine::grain(std::size_t i) const {
  const btRigidBody& b = *bodies_[i];
  GrainState s;
  s.position = fromBt(b.getWorldTransform().getOrigin());
  s.orientation = (fromBt(b.getWorldTransform().getRotation()) * principalToBody_.conjugate()).normalized();
  s.velocity = fromBt(b.getLinearVelocity());
  s.angularVelocity = fromBt(b.getAngularVelocity());
  return s;
}

// The step leaves grain(i) of every grain ready, each thread its block's (so that the rest test,
// which reads the whole pile every step of a relaxation, reads no body of another thread's).
const std::vector<GrainState>& BulletEngine::grains() const {
  if (!statesFresh_) return Engine::grains();
  return grainStates_;
}

void BulletEngine::setGrains(const std::vector<GrainState>& grains) {
  statesFresh_ = false;
  if (grains.size() != bodies_.size()) throw std::invalid_argument("bullet: setGrains needs one state per grain");
  for (std::size_t i = 0; i < grains.size(); ++i) {
    btRigidBody& b = *bodies_[i];
    btTransform t;
    t.setOrigin(toBt(grains[i].position));
    t.setRotation(toBt((grains[i].orientation.normalized() * principalToBody_).normalized()));
    b.setWorldTransform(t);
    b.setInterpolationWorldTransform(t);
    b.setLinearVelocity(toBt(grains[i].velocity));
    b.setAngularVelocity(toBt(grains[i].angularVelocity));
    b.setInterpolationLinearVelocity(toBt(grains[i].velocity));
    b.setInterpolationAngularVelocity(toBt(grains[i].angularVelocity));
    b.clearForces();
    b.updateInertiaTensor();
  }
  force_.assign(grains.size(), Vec3::Zero());
  torque_.assign(grains.size(), Vec3::Zero());
  contactCount_.assign(grains.size(), 0);
  history_.clear();
  placeContainer();
  infra_->world->updateAabbs();
  recordsFresh_ = false;
}

// Layout: per body origin(3) basis(9, row-major) v(3) ω(3) F(3) T(3) contacts(1) = 25; then
// time and pose (3); then the law's history: its length, and per contact the canonical key in
// two 32-bit halves (exact as doubles) and the law's historySize values (the paper's law: F_t
// and the normal dashpot's force).
std::vector<double> BulletEngine::saveState() const {
  std::vector<double> out;
  for (std::size_t i = 0; i < bodies_.size(); ++i) {
    const btTransform& t = bodies_[i]->getWorldTransform();
    for (int k = 0; k < 3; ++k) out.push_back(t.getOrigin()[k]);
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) out.push_back(t.getBasis()[r][k]);
    for (int k = 0; k < 3; ++k) out.push_back(bodies_[i]->getLinearVelocity()[k]);
    for (int k = 0; k < 3; ++k) out.push_back(bodies_[i]->getAngularVelocity()[k]);
    for (int k = 0; k < 3; ++k) out.push_back(force_[i][k]);
    for (int k = 0; k < 3; ++k) out.push_back(torque_[i][k]);
    out.push_back(static_cast<double>(contactCount_[i]));
  }
  out.push_back(time_);
  out.push_back(pose_.offset);
  out.push_back(pose_.velocity);
  out.push_back(static_cast<double>(history_.size()));
  const long size = laws_.grain().historySize;
  for (const HistoryEntry& h : history_) {
    out.push_back(double(h.key >> 32));
    out.push_back(double(h.key & 0xffffffffULL));
    out.insert(out.end(), h.history.values.begin(), h.history.values.begin() + size);
  }
  return out;
}

void BulletEngine::restoreState(const std::vector<double>& state) {
  statesFresh_ = false;
  const std::size_t n = bodies_.size();
  const std::size_t head = n * 25 + 3;
  const std::size_t size = static_cast<std::size_t>(laws_.grain().historySize);
  if (state.size() < head + 1 || state.size() != head + 1 + (2 + size) * static_cast<std::size_t>(state[head]))
    throw std::invalid_argument("bullet: checkpoint does not match this world");
  for (std::size_t i = 0; i < n; ++i) {
    const double* s = &state[i * 25];
    btTransform t;
    t.setOrigin(btVector3(s[0], s[1], s[2]));
    t.setBasis(btMatrix3x3(s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10], s[11]));
    btRigidBody& b = *bodies_[i];
    b.setWorldTransform(t);
    b.setInterpolationWorldTransform(t);
    b.setLinearVelocity(btVector3(s[12], s[13], s[14]));
    b.setAngularVelocity(btVector3(s[15], s[16], s[17]));
    b.setInterpolationLinearVelocity(b.getLinearVelocity());
    b.setInterpolationAngularVelocity(b.getAngularVelocity());
    b.clearForces();
    b.updateInertiaTensor();
    force_[i] = Vec3(s[18], s[19], s[20]);
    torque_[i] = Vec3(s[21], s[22], s[23]);
    contactCount_[i] = static_cast<int>(s[24]);
  }
  time_ = state[n * 25];
  pose_ = {state[n * 25 + 1], state[n * 25 + 2]};
  history_.clear();
  for (std::size_t e = 0; e < static_cast<std::size_t>(state[head]); ++e) {
    const double* s = &state[head + 1 + (2 + size) * e];
    HistoryEntry entry{(static_cast<std::uint64_t>(s[0]) << 32) | static_cast<std::uint64_t>(s[1]), {}};
    std::copy(s + 2, s + 2 + size, entry.history.values.begin());
    history_.push_back(entry);
  }
  placeContainer();
  infra_->world->updateAabbs();
  recordsFresh_ = false;
}

void BulletEngine::setContainerDrive(ContainerDrive drive) {
  drive_ = std::move(drive);
  counters_.drive = static_cast<bool>(drive_);
  if (!drive_) pose_ = {};
}

void BulletEngine::placeContainer() {
  if (!containerBody_) return;
  btTransform t;
  t.setIdentity();
  t.setOrigin(btVector3(0, 0, pose_.offset));
  containerMotion_->setWorldTransform(t);
  containerBody_->setWorldTransform(t);
}

EngineCounters BulletEngine::counters() const {
  EngineCounters c = counters_;
  c.stepsOnFewerThreads = threads_.stepsOnFewer();
  c.threadSwitches = threads_.switches();
  return c;
}

void BulletEngine::step(double dt) {
  const auto stepStart = Clock::now();
  team_.hold(stepThreads(), [&] { takeStep(dt); });
  ++counters_.steps;
  threads_.record(secondsSince(stepStart));
}

void BulletEngine::takeStep(double dt) {
  // The container at the time of this step's collision detection (the start of the step,
  // where the grains are). Its velocity for the dashpots is the drive's, not Bullet's
  // finite difference of the motion state.
  if (drive_) pose_ = drive_(time_);
  placeContainer();
  lastDt_ = dt;
  balanceBlocks();
  infra_->childCache.reach = closingReach(dt);
  infra_->world->stepSimulation(dt, 0);  // exactly one internal step of dt (docs/bullet.md)
  time_ += dt;
  // The state after the step is at time_: so is the container the analysis and the contact
  // records see (the next step places it there again).
  if (drive_) {
    pose_ = drive_(time_);
    placeContainer();
  }
  recordsFresh_ = false;
  grainStates_.resize(bodies_.size());
  team_.forEach(stepThreads(), [&](int thread, int threads) {
    const auto [begin, end] = grainBlock(thread, threads);
    for (std::size_t g = begin; g < end; ++g) grainStates_[g] = grain(g);
  });
  statesFresh_ = true;
}

// The threads' blocks of grains for this step. A grain pair belongs to its lower-indexed grain, so
// equal blocks of grains would give the first block three quarters of the pairs (of two random
// indices, the lower is in the first half with probability 3/4); the blocks are cut instead so
// that each holds the same work: per grain its own passes (kick, rotation, child centres, box,
// about the cost of kGrainWork pair algorithms) and the algorithms it owns. Any contiguous
// blocks give the same bits (evaluatePoints), so the cut changes only the speed.
void BulletEngine::balanceBlocks() {
  constexpr double kGrainWork = 2.5;  // a grain's own passes against one pair's (0.13 ms over 1000 grains, 0.55 ms over 10,000 pairs)
  const int threads = stepThreads();
  const std::size_t n = bodies_.size();
  bounds_.assign(static_cast<std::size_t>(threads) + 1, n);
  bounds_[0] = 0;
  if (threads == 1) return;
  const auto& byGrain = infra_->childCache.byGrain;
  double total = 0.0;
  for (std::size_t g = 0; g < n; ++g) total += kGrainWork + static_cast<double>(byGrain[g].size());
  double done = 0.0;
  int next = 1;
  for (std::size_t g = 0; g < n && next < threads; ++g) {
    done += kGrainWork + static_cast<double>(byGrain[g].size());
    while (next < threads && done >= total * next / threads) bounds_[static_cast<std::size_t>(next++)] = g + 1;
  }
}

// The fastest material point at the time of the collision detection, with the velocities the
// law will see (extrapolated half a step with the previous forces, as in evaluateContacts):
// two grains close at most at twice it, a wall adds its own speed.
double BulletEngine::closingReach(double dt) const {
  double fastest = 0.0;
  const int threads = stepThreads();
  std::vector<double> perBlock(static_cast<std::size_t>(threads), 0.0);  // the fastest of each block
  team_.forEach(threads, [&](int thread, int blocks) {
    const auto [begin, end] = grainBlock(thread, blocks);
    double mine = 0.0;
    for (std::size_t i = begin; i < end; ++i) {
      const btRigidBody& b = *bodies_[i];
      const Vec3 v = fromBt(b.getLinearVelocity()) + (force_[i] / mass_ + gravity_) * (0.5 * dt);
      const Vec3 w = fromBt(b.getAngularVelocity()) + fromBt(b.getInvInertiaTensorWorld() * toBt(torque_[i])) * (0.5 * dt);
      mine = std::max(mine, v.norm() + w.norm() * infra_->childCache.boundingRadius);
    }
    perBlock[static_cast<std::size_t>(thread)] = mine;
  });
  for (double mine : perBlock) fastest = std::max(fastest, mine);
  return contact::windowReach(2.0 * fastest + std::abs(pose_.velocity), dt);
}

// A step's force evaluation: the kinematics the law sees (before collision detection, which
// turns the manifold points into contacts with their relative velocities: processPairs), then
// the law on every contact, the sums, and the forces, history and counts committed. A refresh
// (the contacts of the current positions, for the analysis) does the same without
// extrapolating the velocities and commits nothing.
void BulletEngine::applyContactForces(double dt) { evaluatePoints(dt, /*commit=*/true); }

void BulletEngine::refreshContacts() {
  if (recordsFresh_) return;
  balanceBlocks();
  // After a step the manifolds describe the positions before the integration; the analysis
  // wants contacts of the current positions, so run collision detection once more here.
  contactKinematics(lastDt_, /*extrapolate=*/false);
  infra_->world->performDiscreteCollisionDetection();
  evaluatePoints(lastDt_, /*commit=*/false);
}

// Positions, and the velocities at the time of the positions: Bullet's v is half a step behind
// the positions in the x-sequence of symplectic Euler, so a step extrapolates it with the
// previous step's forces (the same second-order correction as the DEM's).
void BulletEngine::contactKinematics(double dt, bool extrapolate) {
  laws_.prepare(dt);
  const std::size_t n = bodies_.size();
  scratchVelocity_.resize(n);
  scratchAngularVelocity_.resize(n);
  scratchPosition_.resize(n);
  team_.forEach(stepThreads(), [&](int thread, int threads) {
    const auto [begin, end] = grainBlock(thread, threads);
    for (std::size_t i = begin; i < end; ++i) {
      const btRigidBody& b = *bodies_[i];
      scratchPosition_[i] = fromBt(b.getWorldTransform().getOrigin());
      scratchVelocity_[i] = fromBt(b.getLinearVelocity());
      scratchAngularVelocity_[i] = fromBt(b.getAngularVelocity());
      if (extrapolate) {
        scratchVelocity_[i] += (force_[i] / mass_ + gravity_) * (0.5 * dt);
        scratchAngularVelocity_[i] += fromBt(b.getInvInertiaTensorWorld() * toBt(torque_[i])) * (0.5 * dt);
      }
    }
  });
}

// Each thread processes the clump algorithms of its block of grains (a pair's algorithm belongs
// to its lower-indexed grain) and reads their manifolds' points as contacts at once, while they
// are in its cache; then sorts its block's pairs and wall contacts canonically. They come out
// grain by grain, so each list is nearly sorted already: insertion sort.
void BulletEngine::processPairs(const btDispatcherInfo& info) {
  const int threads = stepThreads();
  if (blocks_.size() < static_cast<std::size_t>(threads)) blocks_.resize(static_cast<std::size_t>(threads));
  const ChildCache& cache = infra_->childCache;
  team_.forEach(threads, [&](int t, int nt) {
    if (t == 0) activeBlocks_ = nt;
    Block& block = blocks_[static_cast<std::size_t>(t)];
    block.records.clear();
    block.relative.clear();
    block.law.clear();
    block.pairs.order.clear();
    block.walls.order.clear();
    const auto [begin, end] = grainBlock(t, nt);
    for (std::size_t g = begin; g < end; ++g) {
      block.manifolds.clear();
      for (GrainAlgorithm* algorithm : cache.byGrain[g]) {
        algorithm->process(info);
        algorithm->appendManifolds(block.manifolds);
      }
      for (const btPersistentManifold* manifold : block.manifolds) appendRecords(*manifold, block);
    }
    for (List* list : {&block.pairs, &block.walls}) {
      auto& order = list->order;
      for (std::size_t i = 1; i < order.size(); ++i)
        for (std::size_t j = i; j > 0 && order[j].first < order[j - 1].first; --j) std::swap(order[j], order[j - 1]);
    }
  });
}

// A manifold's points as contact records of the block (A a grain, the lower grain index first),
// with the relative velocity at each point and its law.
void BulletEngine::appendRecords(const btPersistentManifold& manifold, Block& block) const {
  const std::vector<Vec3>& velocity = scratchVelocity_;
  const std::vector<Vec3>& angularVelocity = scratchAngularVelocity_;
  const std::vector<Vec3>& position = scratchPosition_;
  const int index0 = manifold.getBody0()->getUserIndex();
  const int index1 = manifold.getBody1()->getUserIndex();
  for (int p = 0; p < manifold.getNumContacts(); ++p) {
    const btManifoldPoint& pt = manifold.getContactPoint(p);
    // Points within the window's reach have a positive distance (a negative overlap).
    ContactRecord c;
    // A is always a grain. The normal points from body1 to body0.
    const bool flip = index0 == kContainerIndex;
    c.grainA = flip ? index1 : index0;
    c.childA = flip ? pt.m_index1 : pt.m_index0;
    const int other = flip ? index0 : index1;
    const int otherChild = flip ? pt.m_index0 : pt.m_index1;
    Vec3 normal = fromBt(pt.m_normalWorldOnB);
    if (flip) normal = -normal;
    c.overlap = -pt.getDistance();
    c.normal = normal;
    // Bullet's point lies on B's surface; the law's point is mid-overlap (as in the DEM).
    const Vec3 onB = fromBt(flip ? pt.m_positionWorldOnA : pt.m_positionWorldOnB);
    c.point = onB - normal * (0.5 * c.overlap);
    const std::size_t a = static_cast<std::size_t>(c.grainA);
    const Vec3 va = velocity[a] + angularVelocity[a].cross(c.point - position[a]);
    Vec3 relative;
    const contact::PairLaw* law;
    if (other == kContainerIndex) {
      static constexpr int kWallIds[3] = {kCylinderWall, kFloor, kLid};
      c.grainB = kWallIds[otherChild];
      c.childB = -1;
      relative = va - wallVelocity();
      law = &laws_.wall();
    } else {
      c.grainB = other;
      c.childB = otherChild;
      const std::size_t b = static_cast<std::size_t>(other);
      relative = va - (velocity[b] + angularVelocity[b].cross(c.point - position[b]));
      law = &laws_.grain();
    }
    if (c.grainB >= 0 && c.grainA > c.grainB) {
      // Lower grain index first, as in the DEM: A and B swap, the normal and the velocity flip.
      std::swap(c.grainA, c.grainB);
      std::swap(c.childA, c.childB);
      c.normal = -c.normal;
      relative = -relative;
    }
    const auto index = static_cast<std::uint32_t>(block.records.size());
    (c.grainB >= 0 ? block.pairs : block.walls).order.emplace_back(canonicalKey(c), index);
    block.records.push_back(c);
    block.relative.push_back(relative);
    block.law.push_back(law);
  }
}

// The shared law on the entries [begin, end) of a list, in canonical order, with each contact's
// history found by one merge from the first; the entries the window does not reach are dropped
// (order shrinks to the kept ones), the others keep their forces and new history.
void BulletEngine::evaluateList(List& list, Block& block, std::size_t begin, std::size_t end, double dt) const {
  list.evaluated.clear();
  list.history.clear();
  list.deepest = {};
  if (begin == end) {
    list.order.clear();
    return;
  }
  const std::vector<Vec3>& position = scratchPosition_;
  std::size_t previous = static_cast<std::size_t>(
      std::lower_bound(history_.begin(), history_.end(), list.order[begin].first,
                       [](const HistoryEntry& h, std::uint64_t key) { return h.key < key; }) -
      history_.begin());
  std::size_t kept = 0;
  for (std::size_t e = begin; e < end; ++e) {
    const auto entry = list.order[e];
    ContactRecord& c = block.records[entry.second];
    while (previous < history_.size() && history_[previous].key < entry.first) ++previous;
    const HistoryEntry* had =
        previous < history_.size() && history_[previous].key == entry.first ? &history_[previous] : nullptr;
    const std::size_t a = static_cast<std::size_t>(c.grainA);
    double contacts = std::max(contactCount_[a], 1);
    if (c.grainB >= 0) contacts += std::max(contactCount_[static_cast<std::size_t>(c.grainB)], 1);
    contact::ContactInput in;
    in.overlap = c.overlap;
    in.normal = c.normal;
    in.relativeVelocity = block.relative[entry.second];
    if (had) in.previous = had->history;
    in.normalMobility = contacts * mobility_.normal;
    in.tangentialMobility = contacts * mobility_.tangential;
    const contact::PairLaw& law = *block.law[entry.second];
    const contact::ContactForce force = contact::evaluate(law, in, dt);
    if (!(force.fraction > 0.0)) continue;  // the window does not reach this near point: not counted
    ++block.normalCalls;
    if (!law.tangential.none()) ++block.tangentialCalls;
    c.normalForce = force.normalForce;
    c.tangentialForce = force.tangential;
    list.history.push_back({entry.first, force.history});
    list.order[kept++] = entry;
    if (c.overlap > list.deepest.overlap) list.deepest = {c.overlap, c.grainA, c.grainB, c.childA, c.childB};
    Evaluated out;
    out.force = c.normalForce * c.normal + c.tangentialForce;
    out.torqueA = (c.point - position[a]).cross(out.force);
    if (c.grainB >= 0) out.torqueB = (c.point - position[static_cast<std::size_t>(c.grainB)]).cross(out.force);
    list.evaluated.push_back(out);
  }
  list.order.resize(kept);
}

// The law on every contact, each thread on its block's, then each thread sums the forces of its
// own grains: first what earlier blocks' contacts add to them (as grain B), then its pairs, then
// its wall contacts, each in canonical order. So every grain adds its contacts in canonical order
// (the order of the serial sum over all contacts), whatever the thread count, and a run restored
// from a checkpoint adds the same forces in the same order as the uninterrupted run. With commit
// (a step) the forces go to the bodies, and the forces, history and counts become the next
// step's.
void BulletEngine::evaluatePoints(double dt, bool commit) {
  const std::size_t n = bodies_.size();
  scratchForce_.resize(n);
  scratchTorque_.resize(n);
  scratchCounts_.resize(n);
  const int blocks = activeBlocks_;  // the team has this many threads: processPairs was its pass
  // Block t on thread t: the thread that found its contacts.
  team_.forEach(blocks, [&](int t, int) {
    {
      Block& block = blocks_[static_cast<std::size_t>(t)];
      const std::size_t end = grainBlock(t, blocks).second;
      block.normalCalls = block.tangentialCalls = 0;
      evaluateList(block.pairs, block, 0, block.pairs.order.size(), dt);
      evaluateList(block.walls, block, 0, block.walls.order.size(), dt);
      block.outgoing.clear();
      for (std::size_t e = 0; e < block.pairs.order.size(); ++e) {
        const std::size_t b = static_cast<std::size_t>(block.records[block.pairs.order[e].second].grainB);
        if (b >= end) block.outgoing.push_back({static_cast<int>(b), block.pairs.evaluated[e].force, block.pairs.evaluated[e].torqueB});
      }
    }
  });
  // Where each block's new history goes in the canonical order (every block's pairs, then every
  // block's wall contacts): each thread writes its own block's there, and reads it back from
  // there at the next step.
  historyOffset_.assign(2 * static_cast<std::size_t>(blocks) + 1, 0);
  for (int pass = 0, i = 0; pass < 2; ++pass) {
    for (int t = 0; t < blocks; ++t, ++i) {
      const List& list = pass == 0 ? blocks_[static_cast<std::size_t>(t)].pairs : blocks_[static_cast<std::size_t>(t)].walls;
      historyOffset_[static_cast<std::size_t>(i) + 1] = historyOffset_[static_cast<std::size_t>(i)] + list.history.size();
    }
  }
  if (commit) scratchHistory_.resize(historyOffset_.back());
  team_.forEach(blocks, [&](int t, int) {
    {
    const Block& block = blocks_[static_cast<std::size_t>(t)];
    const auto [begin, end] = grainBlock(t, blocks);
    for (std::size_t g = begin; g < end; ++g) {
      scratchForce_[g] = Vec3::Zero();
      scratchTorque_[g] = Vec3::Zero();
      scratchCounts_[g] = 0;
    }
    for (int u = 0; u < t; ++u) {
      for (const Outgoing& o : blocks_[static_cast<std::size_t>(u)].outgoing) {
        const std::size_t g = static_cast<std::size_t>(o.grain);
        if (g < begin || g >= end) continue;
        scratchForce_[g] -= o.force;
        scratchTorque_[g] -= o.torque;
        ++scratchCounts_[g];
      }
    }
    for (std::size_t e = 0; e < block.pairs.order.size(); ++e) {
      const ContactRecord& c = block.records[block.pairs.order[e].second];
      const Evaluated& out = block.pairs.evaluated[e];
      const std::size_t a = static_cast<std::size_t>(c.grainA), b = static_cast<std::size_t>(c.grainB);
      scratchForce_[a] += out.force;
      scratchTorque_[a] += out.torqueA;
      ++scratchCounts_[a];
      if (b < end) {
        scratchForce_[b] -= out.force;
        scratchTorque_[b] -= out.torqueB;
        ++scratchCounts_[b];
      }
    }
    for (std::size_t e = 0; e < block.walls.order.size(); ++e) {
      const std::size_t a = static_cast<std::size_t>(block.records[block.walls.order[e].second].grainA);
      scratchForce_[a] += block.walls.evaluated[e].force;
      scratchTorque_[a] += block.walls.evaluated[e].torqueA;
      ++scratchCounts_[a];
    }
    if (commit) {
      for (std::size_t g = begin; g < end; ++g) {
        bodies_[g]->applyCentralForce(toBt(scratchForce_[g]));
        bodies_[g]->applyTorque(toBt(scratchTorque_[g]));
      }
      const std::size_t i = static_cast<std::size_t>(t);
      std::copy(block.pairs.history.begin(), block.pairs.history.end(), scratchHistory_.begin() + static_cast<long>(historyOffset_[i]));
      std::copy(block.walls.history.begin(), block.walls.history.end(),
                scratchHistory_.begin() + static_cast<long>(historyOffset_[i + static_cast<std::size_t>(blocks)]));
    }
    }
  });
  // The first deepest contact in canonical order, the kernel calls, and the new history in
  // canonical order: every block's pairs, then every block's wall contacts.
  deepest_ = {};
  normalCalls_ = tangentialCalls_ = 0;
  for (int pass = 0; pass < 2; ++pass) {
    for (int t = 0; t < blocks; ++t) {
      const List& list = pass == 0 ? blocks_[static_cast<std::size_t>(t)].pairs : blocks_[static_cast<std::size_t>(t)].walls;
      if (list.deepest.overlap > deepest_.overlap) deepest_ = list.deepest;
    }
  }
  for (int t = 0; t < blocks; ++t) {
    normalCalls_ += blocks_[static_cast<std::size_t>(t)].normalCalls;
    tangentialCalls_ += blocks_[static_cast<std::size_t>(t)].tangentialCalls;
  }
  recordsFresh_ = true;
  if (!commit) return;
  force_.swap(scratchForce_);
  torque_.swap(scratchTorque_);
  history_.swap(scratchHistory_);
  contactCount_.swap(scratchCounts_);
  counters_.normalKernelCalls += normalCalls_;
  counters_.tangentialKernelCalls += tangentialCalls_;
}

void BulletEngine::forEachContact(const std::function<void(const ContactRecord&)>& visit) const {
  if (!recordsFresh_) throw std::logic_error("bullet: the contacts are those before the last step; call refreshContacts()");
  // Canonical order: every block's pairs, then every block's wall contacts. A point the window
  // reached before the spheres meet has a force but no overlap: not a contact.
  for (int pass = 0; pass < 2; ++pass) {
    for (int t = 0; t < activeBlocks_; ++t) {
      const Block& block = blocks_[static_cast<std::size_t>(t)];
      for (const auto& entry : (pass == 0 ? block.pairs : block.walls).order)
        if (block.records[entry.second].overlap > 0.0) visit(block.records[entry.second]);
    }
  }
}

ManifoldCounts BulletEngine::manifoldCounts() const {
  if (!recordsFresh_) throw std::logic_error("bullet: the manifolds are those before the last step; call refreshContacts()");
  ManifoldCounts counts;
  std::vector<std::pair<int, int>> pairs;
  btDispatcher* dispatcher = infra_->world->getDispatcher();
  for (int m = 0; m < dispatcher->getNumManifolds(); ++m) {
    const btPersistentManifold* manifold = dispatcher->getManifoldByIndexInternal(m);
    bool real = false;
    for (int p = 0; p < manifold->getNumContacts(); ++p) real = real || manifold->getContactPoint(p).getDistance() < 0.0;
    if (!real) continue;
    const int i = manifold->getBody0()->getUserIndex(), j = manifold->getBody1()->getUserIndex();
    if (i == kContainerIndex || j == kContainerIndex) {
      ++counts.wallManifolds;
      continue;
    }
    ++counts.contactManifolds;
    pairs.emplace_back(std::min(i, j), std::max(i, j));
  }
  std::sort(pairs.begin(), pairs.end());
  counts.neighbourPairs = static_cast<long>(std::unique(pairs.begin(), pairs.end()) - pairs.begin());
  return counts;
}

}  // namespace interlock::engine::bullet
