#include "engine/bullet/bullet_engine.hpp"

#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/NarrowPhaseCollision/btPersistentManifold.h>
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

/// Bullet's world with the three hooks the engine needs: forces where manifolds are fresh, a
/// timed collision phase, and the rotation integrated by the DEM's free-rotor code.
class World final : public btDiscreteDynamicsWorld {
 public:
  World(btDispatcher* d, btBroadphaseInterface* b, btConstraintSolver* s, btCollisionConfiguration* c,
        BulletEngine& owner, StepProfile& profile, ChildCache& cache)
      : btDiscreteDynamicsWorld(d, b, s, c), owner_(owner), profile_(profile), cache_(cache) {}

  void performDiscreteCollisionDetection() override {
    auto start = Clock::now();
    updateAabbs();
    computeOverlappingPairs();
    profile_.broadphase += secondsSince(start);
    start = Clock::now();
    fillChildCache();
    getDispatcher()->dispatchAllCollisionPairs(getBroadphase()->getOverlappingPairCache(), getDispatchInfo(),
                                               getDispatcher());
    profile_.contactParts[0].seconds += secondsSince(start);
  }

 protected:
  // One step of only what the scene uses. Bullet's own internalSingleStepSimulation would also
  // predict transforms for CCD (predictUnconstraintMotion), build simulation islands, run the
  // constraint solver and update the activation states, none of which acts here: every body has
  // CF_NO_CONTACT_RESPONSE and DISABLE_DEACTIVATION, no damping, no CCD, and no constraint
  // exists. What is left (stepSimulation still saves the kinematic state, applies gravity and
  // clears the forces around it): collision detection at this step's positions, the contact
  // law on its manifolds, the velocity kick the solver would give, and the transforms.
  void internalSingleStepSimulation(btScalar timeStep) override {
    btDispatcherInfo& dispatchInfo = getDispatchInfo();
    dispatchInfo.m_timeStep = timeStep;
    dispatchInfo.m_stepCount = 0;
    performDiscreteCollisionDetection();
    auto start = Clock::now();
    owner_.applyContactForces(timeStep);
    profile_.contactParts[1].seconds += secondsSince(start);
    start = Clock::now();
    kickVelocities(timeStep);
    profile_.integration += secondsSince(start);
    integrateTransforms(timeStep);
  }

  // v += F/m dt and ω += I⁻¹T dt for every grain, with gravity in F (applyGravity): the
  // expressions of btSequentialImpulseConstraintSolver::initSolverBody and writeBackBodies
  // (and writebackVelocity's zero delta), so that the bits are those its solver gave.
  void kickVelocities(btScalar timeStep) {
    const btVector3 zero(0, 0, 0);
    for (int i = 0; i < m_nonStaticRigidBodies.size(); ++i) {
      btRigidBody* body = m_nonStaticRigidBodies[i];
      if (body->isStaticOrKinematicObject() || !body->getInvMass()) continue;
      const btVector3 linear = body->getTotalForce() * body->getInvMass() * timeStep;
      const btVector3 angular = body->getTotalTorque() * body->getInvInertiaTensorWorld() * timeStep;
      body->setLinearVelocity((body->getLinearVelocity() + zero) + linear);
      body->setAngularVelocity((body->getAngularVelocity() + zero) + angular);
    }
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
    for (int i = 0; i < m_nonStaticRigidBodies.size(); ++i) {
      btRigidBody* body = m_nonStaticRigidBodies[i];
      if (body->isKinematicObject() || body->getUserIndex() < 0) continue;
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
    }
    profile_.integration += secondsSince(start);
  }

 private:
  // Child centres of every grain at the current positions, for the clump algorithms.
  void fillChildCache() {
    const int k = cache_.childrenPerGrain;
    const btCollisionObjectArray& objects = getCollisionObjectArray();
    for (int o = 0; o < objects.size(); ++o) {
      const int grain = objects[o]->getUserIndex();
      if (grain < 0) continue;
      const auto* compound = static_cast<const btCompoundShape*>(objects[o]->getCollisionShape());
      const btTransform& t = objects[o]->getWorldTransform();
      btVector3* out = &cache_.centres[static_cast<std::size_t>(grain * k)];
      for (int c = 0; c < k; ++c) out[c] = t * compound->getChildTransform(c).getOrigin();
      cache_.track(grain, t);
    }
  }

  BulletEngine& owner_;
  StepProfile& profile_;
  ChildCache& cache_;
};

struct Infrastructure {
  btDefaultCollisionConfiguration configuration;
  btCollisionDispatcher dispatcher{&configuration};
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
  if (!(mass_ > 0.0)) throw std::invalid_argument("bullet: grain mass must be positive (density, volume)");
  infra_ = std::make_unique<Infrastructure>();
  // Grain pairs and grain-container pairs go to our algorithms (clump_algorithms.hpp); they
  // must be registered before any body is added.
  infra_->dispatcher.registerCollisionCreateFunc(COMPOUND_SHAPE_PROXYTYPE, COMPOUND_SHAPE_PROXYTYPE, &infra_->pairCreate);
  infra_->dispatcher.registerCollisionCreateFunc(COMPOUND_SHAPE_PROXYTYPE, kContainerShapeType, &infra_->containerCreate);
  infra_->dispatcher.registerCollisionCreateFunc(kContainerShapeType, COMPOUND_SHAPE_PROXYTYPE, &infra_->containerCreate);
  infra_->dispatcher.setNearCallback(&clumpNearCallback);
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
    bodies_.push_back(std::move(body));
  }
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

void BulletEngine::setGrains(const std::vector<GrainState>& grains) {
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
// time and pose (3); then the dashpots' history: its length, and per contact the canonical
// key in two 32-bit halves (exact as doubles), F_t and the normal dashpot's force.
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
  for (const ContactHistory& h : history_) {
    for (double v : {double(h.key >> 32), double(h.key & 0xffffffffULL), h.tangential.x(), h.tangential.y(),
                     h.tangential.z(), h.damping})
      out.push_back(v);
  }
  return out;
}

void BulletEngine::restoreState(const std::vector<double>& state) {
  const std::size_t n = bodies_.size();
  const std::size_t head = n * 25 + 3;
  if (state.size() < head + 1 || state.size() != head + 1 + 6 * static_cast<std::size_t>(state[head]))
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
    const double* s = &state[head + 1 + 6 * e];
    const std::uint64_t key = (static_cast<std::uint64_t>(s[0]) << 32) | static_cast<std::uint64_t>(s[1]);
    history_.push_back({key, Vec3(s[2], s[3], s[4]), s[5]});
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

void BulletEngine::step(double dt) {
  // The container at the time of this step's collision detection (the start of the step,
  // where the grains are). Its velocity for the dashpots is the drive's, not Bullet's
  // finite difference of the motion state.
  if (drive_) pose_ = drive_(time_);
  placeContainer();
  lastDt_ = dt;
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
  ++counters_.steps;
}

// The fastest material point at the time of the collision detection, with the velocities the
// law will see (extrapolated half a step with the previous forces, as in evaluateContacts):
// two grains close at most at twice it, a wall adds its own speed.
double BulletEngine::closingReach(double dt) const {
  double fastest = 0.0;
  for (std::size_t i = 0; i < bodies_.size(); ++i) {
    const btRigidBody& b = *bodies_[i];
    const Vec3 v = fromBt(b.getLinearVelocity()) + (force_[i] / mass_ + gravity_) * (0.5 * dt);
    const Vec3 w = fromBt(b.getAngularVelocity()) + fromBt(b.getInvInertiaTensorWorld() * toBt(torque_[i])) * (0.5 * dt);
    fastest = std::max(fastest, v.norm() + w.norm() * infra_->childCache.boundingRadius);
  }
  return contact::windowReach(2.0 * fastest + std::abs(pose_.velocity), dt);
}

// A force evaluation in four named phases: the kinematics the law sees, the manifold points
// as records in canonical order, the law on every point, and (for a step) committing the
// forces, the history and the counts. A refresh (the contacts of the current positions, for
// the analysis) runs the first three without extrapolating the velocities and commits nothing.
void BulletEngine::applyContactForces(double dt) {
  contactKinematics(dt, /*extrapolate=*/true);
  collectPoints();
  evaluatePoints(dt);
  commitForces();
}

void BulletEngine::refreshContacts() {
  if (recordsFresh_) return;
  // After a step the manifolds describe the positions before the integration; the analysis
  // wants contacts of the current positions, so run collision detection once more here.
  infra_->world->performDiscreteCollisionDetection();
  contactKinematics(lastDt_, /*extrapolate=*/false);
  collectPoints();
  evaluatePoints(lastDt_);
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
  for (std::size_t i = 0; i < n; ++i) {
    const btRigidBody& b = *bodies_[i];
    scratchPosition_[i] = fromBt(b.getWorldTransform().getOrigin());
    scratchVelocity_[i] = fromBt(b.getLinearVelocity());
    scratchAngularVelocity_[i] = fromBt(b.getAngularVelocity());
    if (extrapolate) {
      scratchVelocity_[i] += (force_[i] / mass_ + gravity_) * (0.5 * dt);
      scratchAngularVelocity_[i] += fromBt(b.getInvInertiaTensorWorld() * toBt(torque_[i])) * (0.5 * dt);
    }
  }
}

// Every manifold point as a contact record (A a grain, the lower grain index first), with the
// relative velocity at its point and its law; order_ sorts them canonically.
void BulletEngine::collectPoints() {
  const std::vector<Vec3>& velocity = scratchVelocity_;
  const std::vector<Vec3>& angularVelocity = scratchAngularVelocity_;
  const std::vector<Vec3>& position = scratchPosition_;
  records_.clear();
  scratchRelative_.clear();
  scratchLaw_.clear();
  const Vec3 wallVelocity(0, 0, pose_.velocity);
  btDispatcher* dispatcher = infra_->world->getDispatcher();
  const int manifolds = dispatcher->getNumManifolds();
  for (int m = 0; m < manifolds; ++m) {
    const btPersistentManifold* manifold = dispatcher->getManifoldByIndexInternal(m);
    const int index0 = manifold->getBody0()->getUserIndex();
    const int index1 = manifold->getBody1()->getUserIndex();
    for (int p = 0; p < manifold->getNumContacts(); ++p) {
      const btManifoldPoint& pt = manifold->getContactPoint(p);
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
        relative = va - wallVelocity;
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
      records_.push_back(c);
      scratchRelative_.push_back(relative);
      scratchLaw_.push_back(law);
    }
  }
  // Evaluate and sum in a canonical order, not in the dispatcher's manifold order (which
  // depends on the broadphase's history): a run restored from a checkpoint then adds the same
  // forces in the same order as the uninterrupted run, bit for bit, and the tangential history
  // (sorted by the same key) is found by one merge. Sorting packed integer keys is much cheaper
  // than sorting the records themselves; the records stay where they are and are read through
  // order_ (here and in forEachContact). While no manifold was created or released, the
  // dispatcher keeps its manifolds where they were and the last step's permutation (sorted_)
  // is still the sorted one: it is checked (same size, keys strictly increasing) and reused;
  // otherwise the keys are sorted afresh. Either way order_ is the one sorted order.
  const std::size_t count = records_.size();
  bool reused = sorted_.size() == count;
  for (std::size_t e = 0; reused && e < count; ++e) {
    sorted_[e].first = canonicalKey(records_[sorted_[e].second]);
    reused = e == 0 || sorted_[e - 1].first < sorted_[e].first;
  }
  if (!reused) {
    sorted_.resize(count);
    for (std::size_t r = 0; r < count; ++r) sorted_[r] = {canonicalKey(records_[r]), static_cast<std::uint32_t>(r)};
    std::sort(sorted_.begin(), sorted_.end());
  }
  order_ = sorted_;
}

// The shared law on every point, in canonical order: the records the window reached keep their
// forces (order_ shrinks to them), summed per grain into the scratch force and torque, with the
// new history and contact counts beside them.
void BulletEngine::evaluatePoints(double dt) {
  const std::size_t n = bodies_.size();
  const std::vector<Vec3>& position = scratchPosition_;
  std::vector<Vec3>& force = scratchForce_;
  std::vector<Vec3>& torque = scratchTorque_;
  force.assign(n, Vec3::Zero());
  torque.assign(n, Vec3::Zero());
  deepest_ = {};
  std::size_t kept = 0;
  std::size_t previous = 0;
  std::vector<ContactHistory>& history = scratchHistory_;
  history.clear();
  std::vector<int>& counts = scratchCounts_;
  counts.assign(n, 0);
  normalCalls_ = tangentialCalls_ = 0;
  for (const auto& entry : order_) {
    ContactRecord& c = records_[entry.second];
    const Vec3& relative = scratchRelative_[entry.second];
    while (previous < history_.size() && history_[previous].key < entry.first) ++previous;
    const ContactHistory* had =
        previous < history_.size() && history_[previous].key == entry.first ? &history_[previous] : nullptr;
    const std::size_t a = static_cast<std::size_t>(c.grainA);
    double contacts = std::max(contactCount_[a], 1);
    if (c.grainB >= 0) contacts += std::max(contactCount_[static_cast<std::size_t>(c.grainB)], 1);
    contact::ContactInput in;
    in.overlap = c.overlap;
    in.normal = c.normal;
    in.relativeVelocity = relative;
    if (had) {
      in.previousDamping = had->damping;
      in.previousTangential = had->tangential;
    }
    in.normalMobility = contacts * mobility_.normal;
    in.tangentialMobility = contacts * mobility_.tangential;
    const contact::ContactForce law = contact::evaluate(*scratchLaw_[entry.second], in, dt);
    if (!(law.fraction > 0.0)) continue;  // the window does not reach this near point: not counted
    ++normalCalls_;
    if (!scratchLaw_[entry.second]->tangential.none()) ++tangentialCalls_;
    c.normalForce = law.normalForce;
    c.tangentialForce = law.tangential;
    history.push_back({entry.first, c.tangentialForce, law.damping});
    order_[kept++] = entry;
    if (c.overlap > deepest_.overlap) deepest_ = {c.overlap, c.grainA, c.grainB, c.childA, c.childB};
    const Vec3 f = c.normalForce * c.normal + c.tangentialForce;
    force[a] += f;
    torque[a] += (c.point - position[a]).cross(f);
    ++counts[a];
    if (c.grainB >= 0) {
      const std::size_t b = static_cast<std::size_t>(c.grainB);
      force[b] -= f;
      torque[b] -= (c.point - position[b]).cross(f);
      ++counts[b];
    }
  }
  order_.resize(kept);
  recordsFresh_ = true;
}

// A step's forces go to the bodies and become the previous forces of the next step's
// extrapolation; the evaluation's history and counts become the dashpots' state.
void BulletEngine::commitForces() {
  for (std::size_t i = 0; i < bodies_.size(); ++i) {
    bodies_[i]->applyCentralForce(toBt(scratchForce_[i]));
    bodies_[i]->applyTorque(toBt(scratchTorque_[i]));
  }
  force_.swap(scratchForce_);
  torque_.swap(scratchTorque_);
  history_.swap(scratchHistory_);
  contactCount_.swap(scratchCounts_);
  counters_.normalKernelCalls += normalCalls_;
  counters_.tangentialKernelCalls += tangentialCalls_;
}

void BulletEngine::forEachContact(const std::function<void(const ContactRecord&)>& visit) const {
  if (!recordsFresh_) throw std::logic_error("bullet: the contacts are those before the last step; call refreshContacts()");
  // A point the window reached before the spheres meet has a force but no overlap: not a contact.
  for (const auto& entry : order_)
    if (records_[entry.second].overlap > 0.0) visit(records_[entry.second]);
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
