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

// Bullet's BT_ENABLE_GYROSCOPIC_FORCE_IMPLICIT_BODY takes one Newton step of the body-frame
// Euler equations, but solves it with btMatrix3x3::solve33, whose determinant test uses an
// absolute epsilon (SIMD_EPSILON): for centimetre grains (I ~ 1e-8 kg m², det ~ 1e-24) it
// returns zero and the gyroscopic term silently vanishes. The same Newton step is taken here in
// Eigen, scale-free, and handed to Bullet as the torque that produces it; the body flag is off.
// For the isotropic grains of the paper's family the term is exactly zero.
Vec3 gyroscopicTorque(const btRigidBody& body, double dt) {
  const btVector3 local = body.getLocalInertia();
  const Vec3 inertia(local.x(), local.y(), local.z());
  if (inertia.maxCoeff() - inertia.minCoeff() <= 1e-12 * inertia.maxCoeff()) return Vec3::Zero();
  const Quat q = fromBt(body.getWorldTransform().getRotation());
  const Vec3 omegaWorld = fromBt(body.getAngularVelocity());
  const Vec3 w = q.conjugate() * omegaWorld;  // body frame
  const Eigen::Matrix3d I = inertia.asDiagonal();
  auto skew = [](const Vec3& v) {
    Eigen::Matrix3d m;
    m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return m;
  };
  const Vec3 residual = dt * w.cross(I * w);
  const Eigen::Matrix3d jacobian = I + dt * (skew(w) * I - skew(I * w));
  const Vec3 w2 = w - jacobian.partialPivLu().solve(residual);
  // The torque whose impulse over dt changes ω by (w2 − w): T = R I (w2 − w) / dt.
  return q * (I * (w2 - w)) / dt;
}

}  // namespace

/// Bullet's world with the two hooks the engine needs: forces where manifolds are fresh, and
/// a timed collision phase.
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
    profile_.narrowphase += secondsSince(start);
  }

 protected:
  void solveConstraints(btContactSolverInfo& info) override {
    // Here the manifolds were computed at the positions of this step (NOTES §4): apply the
    // contact law, then let the solver integrate the velocities with those forces.
    auto start = Clock::now();
    owner_.applyContactForces(info.m_timeStep);
    profile_.forces += secondsSince(start);
    start = Clock::now();
    btDiscreteDynamicsWorld::solveConstraints(info);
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
  // absolute amount (0.02 m and 0.05 m), several grain diameters here (NOTES §4).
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
  infra_->pairCreate.cache = &infra_->childCache;
  infra_->containerCreate.cache = &infra_->childCache;
  infra_->world = std::make_unique<World>(&infra_->dispatcher, &infra_->broadphase, &infra_->solver,
                                          &infra_->configuration, *this, profile_, infra_->childCache);
  infra_->world->setGravity(btVector3(0, 0, 0));  // Bullet's default is (0, -10, 0)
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
  grainShape_ = std::make_unique<btCompoundShape>(true, static_cast<int>(shape.childCenters.size()));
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
  cache.centres.assign(spec.grains.size() * shape.childCenters.size(), btVector3(0, 0, 0));

  grainLaw_ = contact::makePairLaw(0.5 * mass_, spec.law);
  wallLaw_ = contact::makePairLaw(mass_, spec.law);
  friction_ = spec.friction;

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
    body->setFlags(0);  // the gyroscopic term is ours (gyroscopicTorque), see there why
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
  placeContainer();
  infra_->world->updateAabbs();
  recordsFresh_ = false;
}

// Layout per body: origin(3) basis(9, row-major) v(3) ω(3) F(3) T(3) = 24, then time and pose.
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
  }
  out.push_back(time_);
  out.push_back(pose_.offset);
  out.push_back(pose_.velocity);
  return out;
}

void BulletEngine::restoreState(const std::vector<double>& state) {
  const std::size_t n = bodies_.size();
  if (state.size() != n * 24 + 3) throw std::invalid_argument("bullet: checkpoint does not match this world");
  for (std::size_t i = 0; i < n; ++i) {
    const double* s = &state[i * 24];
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
  }
  time_ = state[n * 24];
  pose_ = {state[n * 24 + 1], state[n * 24 + 2]};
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
  infra_->world->stepSimulation(dt, 0);  // exactly one internal step of dt (NOTES §4)
  time_ += dt;
  recordsFresh_ = false;
  ++counters_.steps;
}

void BulletEngine::applyContactForces(double dt) {
  evaluateContacts(dt, /*apply=*/true);
}

void BulletEngine::evaluateContacts(double dt, bool apply) const {
  const std::size_t n = bodies_.size();
  // Velocities at the time of the positions: Bullet's v is half a step behind the positions
  // in the x-sequence of symplectic Euler, so extrapolate with the previous step's forces
  // (the same second-order correction as the DEM's).
  std::vector<Vec3>& velocity = scratchVelocity_;
  std::vector<Vec3>& angularVelocity = scratchAngularVelocity_;
  std::vector<Vec3>& position = scratchPosition_;
  velocity.resize(n);
  angularVelocity.resize(n);
  position.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const btRigidBody& b = *bodies_[i];
    position[i] = fromBt(b.getWorldTransform().getOrigin());
    velocity[i] = fromBt(b.getLinearVelocity());
    angularVelocity[i] = fromBt(b.getAngularVelocity());
    if (apply) {
      velocity[i] += (force_[i] / mass_ + gravity_) * (0.5 * dt);
      angularVelocity[i] += fromBt(b.getInvInertiaTensorWorld() * toBt(torque_[i])) * (0.5 * dt);
    }
  }
  std::vector<Vec3>& force = scratchForce_;
  std::vector<Vec3>& torque = scratchTorque_;
  force.assign(n, Vec3::Zero());
  torque.assign(n, Vec3::Zero());
  records_.clear();
  const Vec3 wallVelocity(0, 0, pose_.velocity);
  btDispatcher* dispatcher = infra_->world->getDispatcher();
  const int manifolds = dispatcher->getNumManifolds();
  for (int m = 0; m < manifolds; ++m) {
    const btPersistentManifold* manifold = dispatcher->getManifoldByIndexInternal(m);
    const int index0 = manifold->getBody0()->getUserIndex();
    const int index1 = manifold->getBody1()->getUserIndex();
    for (int p = 0; p < manifold->getNumContacts(); ++p) {
      const btManifoldPoint& pt = manifold->getContactPoint(p);
      if (!(pt.getDistance() < 0.0)) continue;  // empty or merely near: no real overlap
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
        law = &wallLaw_;
      } else {
        c.grainB = other;
        c.childB = otherChild;
        const std::size_t b = static_cast<std::size_t>(other);
        relative = va - (velocity[b] + angularVelocity[b].cross(c.point - position[b]));
        law = &grainLaw_;
      }
      c.normalForce = contact::normalForce(*law, c.overlap, relative.dot(normal));
      if (apply) ++counters_.normalKernelCalls;
      if (friction_) {
        c.tangentialForce = contact::tangentialForce(*law, c.normalForce, relative, normal);
        if (apply) ++counters_.tangentialKernelCalls;
      }
      if (c.grainB >= 0 && c.grainA > c.grainB) {
        // Lower grain index first, as in the DEM: A and B swap, the normal and the force on A flip.
        std::swap(c.grainA, c.grainB);
        std::swap(c.childA, c.childB);
        c.normal = -c.normal;
        c.tangentialForce = -c.tangentialForce;
      }
      records_.push_back(c);
    }
  }
  // Sum in a canonical order, not in the dispatcher's manifold order (which depends on the
  // broadphase's history): a run restored from a checkpoint then adds the same forces in the
  // same order as the uninterrupted run, bit for bit. Sorting packed integer keys is much
  // cheaper than sorting the records themselves; the records stay where they are and are read
  // through order_ (here and in forEachContact).
  order_.resize(records_.size());
  for (std::size_t r = 0; r < records_.size(); ++r) order_[r] = {canonicalKey(records_[r]), static_cast<std::uint32_t>(r)};
  std::sort(order_.begin(), order_.end());
  deepest_ = {};
  for (const auto& entry : order_) {
    const ContactRecord& c = records_[entry.second];
    if (c.overlap > deepest_.overlap) deepest_ = {c.overlap, c.grainA, c.grainB, c.childA, c.childB};
    const Vec3 f = c.normalForce * c.normal + c.tangentialForce;
    const std::size_t a = static_cast<std::size_t>(c.grainA);
    force[a] += f;
    torque[a] += (c.point - position[a]).cross(f);
    if (c.grainB >= 0) {
      const std::size_t b = static_cast<std::size_t>(c.grainB);
      force[b] -= f;
      torque[b] -= (c.point - position[b]).cross(f);
    }
  }
  recordsFresh_ = true;
  if (!apply) return;
  for (std::size_t i = 0; i < n; ++i) {
    bodies_[i]->applyCentralForce(toBt(force[i]));
    bodies_[i]->applyTorque(toBt(torque[i] + gyroscopicTorque(*bodies_[i], dt)));
  }
  force_.swap(force);
  torque_.swap(torque);
}

void BulletEngine::refreshContacts() const {
  // After a step the manifolds describe the positions before the integration; the analysis
  // wants contacts of the current positions, so run collision detection once more here.
  infra_->world->performDiscreteCollisionDetection();
  evaluateContacts(lastDt_, /*apply=*/false);
}

void BulletEngine::forEachContact(const std::function<void(const ContactRecord&)>& visit) const {
  if (!recordsFresh_) refreshContacts();
  for (const auto& entry : order_) visit(records_[entry.second]);
}

ManifoldCounts BulletEngine::manifoldCounts() const {
  if (!recordsFresh_) refreshContacts();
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
