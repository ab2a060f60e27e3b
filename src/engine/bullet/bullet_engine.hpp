#pragma once
// The Bullet engine: every grain a btRigidBody with a btCompoundShape of sphere children, the
// container a kinematic body with an analytic shape, and the shared contact law applied to
// Bullet's own manifolds (docs/bullet.md).
//
// Step (btDiscreteDynamicsWorld::stepSimulation, Bullet 3.24): saveKinematicState ->
// applyGravity -> internalSingleStepSimulation [ours: collision detection -> contact forces
// from the fresh manifolds -> v += F/m dt, ω += I⁻¹ T dt as Bullet's solver would ->
// integrateTransforms (x += v dt, the DEM's free rotation)] -> clearForces.
// Bullet's own contact response is off (CF_NO_CONTACT_RESPONSE): no solver, islands or CCD run.
//
// Threads: every pass but Bullet's broadphase and the per-grain sums runs on the step's threads
// (OpenMP; engine/thread_choice.hpp picks how many), each pass partitioned the same way so that
// a grain's data stays on one core where it can. The results do not depend on the count: every
// contact is evaluated alone and the sums are taken in one canonical order (docs/bullet.md,
// "Threads"). Debian's Bullet is built without BT_THREADSAFE, so its own btParallelFor and task
// schedulers run on the calling thread only; the threads are ours, the passes Bullet's.

#include <cstdint>
#include <memory>
#include <vector>

#include "engine/engine.hpp"
#include "engine/step_team.hpp"
#include "engine/thread_choice.hpp"

class btRigidBody;
class btPersistentManifold;
struct btDispatcherInfo;
class btSphereShape;
class btCollisionShape;
class btDefaultMotionState;

namespace interlock::engine::bullet {

class ContainerShape;
class ClumpShape;
class World;
struct Infrastructure;

/// Per body pair, the manifolds holding at least one point of real overlap.
struct ManifoldCounts {
  long contactManifolds = 0;  ///< C·N/2: grain-grain manifolds with a point at distance < 0
  long neighbourPairs = 0;    ///< Z·N/2: grain pairs with at least one such manifold
  long wallManifolds = 0;
};

class BulletEngine final : public Engine {
 public:
  explicit BulletEngine(const WorldSpec& spec);
  ~BulletEngine() override;

  std::string name() const override { return "bullet"; }
  void step(double dt) override;
  double time() const override { return time_; }
  void setTime(double time) override { time_ = time; }
  std::size_t grainCount() const override { return bodies_.size(); }
  GrainState grain(std::size_t index) const override;
  const std::vector<GrainState>& grains() const override;
  void setGrains(const std::vector<GrainState>& grains) override;
  std::vector<double> saveState() const override;
  void restoreState(const std::vector<double>& state) override;
  void setContainerDrive(ContainerDrive drive) override;
  ContainerPose containerPose() const override { return pose_; }
  void refreshContacts() override;
  void forEachContact(const std::function<void(const ContactRecord&)>& visit) const override;
  DeepestContact deepestContact() const override { return deepest_; }
  EngineCounters counters() const override;
  StepProfile profile() const override { return profile_; }

  /// Z and C counted from Bullet's manifolds at the current positions (after refreshContacts).
  ManifoldCounts manifoldCounts() const;

  /// Called from the world's step, after collision detection: the contact law on every manifold point.
  void applyContactForces(double dt);
  /// Threads of the step being taken (the world's passes use them too), and the team that runs
  /// its passes.
  int stepThreads() const { return threads_.threads(); }
  StepTeam& team() const { return team_; }
  /// The grains [begin, end) that thread `t` of `threads` holds in every pass of this step:
  /// contiguous blocks in thread order (balanceBlocks).
  std::pair<std::size_t, std::size_t> grainBlock(int t, int threads) const {
    if (threads != static_cast<int>(bounds_.size()) - 1) return {bodies_.size() * t / threads, bodies_.size() * (t + 1) / threads};
    return {bounds_[static_cast<std::size_t>(t)], bounds_[static_cast<std::size_t>(t) + 1]};
  }
  /// Positions, and the velocities at the positions' time, for the contacts (before collision detection).
  void contactKinematics(double dt, bool extrapolate);
  /// Every clump algorithm processed and its manifold points read as contacts, each thread on
  /// the algorithms of its block of grains (called from the world's collision detection).
  void processPairs(const btDispatcherInfo& info);

 private:
  void placeContainer();
  // The law on every contact, the sums, and (a step) the forces given to the bodies.
  void evaluatePoints(double dt, bool commit);
  void takeStep(double dt);  // the step, on the held team
  double closingReach(double dt) const;  // contact::windowReach for the fastest pair this step
  void balanceBlocks();

  std::unique_ptr<Infrastructure> infra_;
  std::vector<std::unique_ptr<btSphereShape>> childShapes_;
  std::unique_ptr<ClumpShape> grainShape_;
  std::vector<std::unique_ptr<btRigidBody>> bodies_;
  std::unique_ptr<ContainerShape> containerShape_;
  std::unique_ptr<btDefaultMotionState> containerMotion_;
  std::unique_ptr<btRigidBody> containerBody_;

  Quat principalToBody_ = Quat::Identity();
  Vec3 principalInertia_ = Vec3::Ones();
  std::vector<double> childRadius_;
  contact::StepLaws laws_;  // grain-grain and grain-wall, for the step being taken
  Vec3 gravity_ = Vec3::Zero();
  ContainerDrive drive_;
  ContainerPose pose_;
  double time_ = 0.0;

  // Forces of the previous step (for the velocity extrapolation of the dashpots).
  std::vector<Vec3> force_, torque_;
  bool recordsFresh_ = false;  // the blocks' records describe the current positions
  bool statesFresh_ = false;   // grainStates_ holds grain(i) of the current state (filled by the step)
  DeepestContact deepest_;
  // Per-step scratch buffers, kept to avoid allocations.
  std::vector<Vec3> scratchVelocity_, scratchAngularVelocity_, scratchPosition_, scratchForce_, scratchTorque_;
  // The law's history (contact::ContactHistory, opaque here): every contact of the last applied
  // evaluation, in canonical order (canonicalKey); and each grain's number of contacts there
  // (the network mobility).
  struct HistoryEntry {
    std::uint64_t key;
    contact::ContactHistory history;
  };
  std::vector<HistoryEntry> history_, scratchHistory_;
  std::vector<std::size_t> historyOffset_;  // where each block's pairs, then walls, go in scratchHistory_
  // A contact's law, evaluated: what it adds to each grain.
  struct Evaluated {
    Vec3 force;    // on A (unit: N); −force on B
    Vec3 torqueA;  // about A's centre (unit: N m)
    Vec3 torqueB;  // of −force about B's centre (unit: N m)
  };
  // What a contact adds to a grain B that another thread's block holds (unit: N, N m).
  struct Outgoing {
    int grain;
    Vec3 force, torque;
  };
  // The contacts of one thread's block of grains (grainBlock), as grain A: the lower-indexed
  // grain of a pair, the grain of a wall contact. Its grain pairs and its wall contacts are kept
  // apart, each in canonical order: the blocks' pairs in block order, then their wall contacts,
  // are every contact in canonical order, for any thread count.
  struct List {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> order;  // canonical key, record; the kept ones after the law
    std::vector<Evaluated> evaluated;                            // per kept entry
    std::vector<HistoryEntry> history;                           // per kept entry: the new history
    DeepestContact deepest;                                      // the first deepest of the list
  };
  struct alignas(64) Block {
    std::vector<const btPersistentManifold*> manifolds;  // of one grain's algorithms (scratch)
    std::vector<ContactRecord> records;
    std::vector<Vec3> relative;                  // per record: relative velocity at its point
    std::vector<const contact::PairLaw*> law;    // per record: grain or wall law
    List pairs, walls;
    std::vector<Outgoing> outgoing;  // to grains of later blocks, in canonical order
    long normalCalls = 0, tangentialCalls = 0;
  };
  std::vector<Block> blocks_;
  std::vector<std::size_t> bounds_;  // the step's blocks of grains: thread t holds [bounds_[t], bounds_[t + 1])
  int activeBlocks_ = 0;  // blocks of the last collision detection
  void appendRecords(const btPersistentManifold& manifold, Block& block) const;
  Vec3 wallVelocity() const { return Vec3(0, 0, pose_.velocity); }
  void evaluateList(List& list, Block& block, std::size_t begin, std::size_t end, double dt) const;
  std::vector<int> contactCount_, scratchCounts_;
  long normalCalls_ = 0, tangentialCalls_ = 0;  // of the last evaluation
  contact::BodyMobility mobility_;  // of one grain, for the implicit dashpots
  ThreadChoice threads_{1, false};
  mutable StepTeam team_;
  EngineCounters counters_;
  StepProfile profile_{0.0, 0.0, {{{"manifolds", 0.0}, {"law", 0.0}}}};
  double lastDt_ = 0.0;
};

}  // namespace interlock::engine::bullet
