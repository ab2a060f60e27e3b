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

#include <cstdint>
#include <memory>
#include <vector>

#include "engine/engine.hpp"

class btRigidBody;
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
  void setGrains(const std::vector<GrainState>& grains) override;
  std::vector<double> saveState() const override;
  void restoreState(const std::vector<double>& state) override;
  void setContainerDrive(ContainerDrive drive) override;
  ContainerPose containerPose() const override { return pose_; }
  void refreshContacts() override;
  void forEachContact(const std::function<void(const ContactRecord&)>& visit) const override;
  DeepestContact deepestContact() const override { return deepest_; }
  EngineCounters counters() const override { return counters_; }
  StepProfile profile() const override { return profile_; }

  /// Z and C counted from Bullet's manifolds at the current positions (after refreshContacts).
  ManifoldCounts manifoldCounts() const;

  /// Called from the world's step, after collision detection: the contact law on every manifold point.
  void applyContactForces(double dt);

 private:
  void placeContainer();
  // The phases of a force evaluation (applyContactForces, refreshContacts).
  void contactKinematics(double dt, bool extrapolate);
  void collectPoints();
  void evaluatePoints(double dt);
  void commitForces();
  double closingReach(double dt) const;  // contact::windowReach for the fastest pair this step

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

  // Forces of the previous step (for the velocity extrapolation of the dashpots) and the
  // contact records of the last evaluation.
  std::vector<Vec3> force_, torque_;
  std::vector<ContactRecord> records_;
  bool recordsFresh_ = false;  // records_ describe the current positions
  DeepestContact deepest_;
  // Per-step scratch buffers, kept to avoid allocations.
  std::vector<Vec3> scratchVelocity_, scratchAngularVelocity_, scratchPosition_, scratchForce_, scratchTorque_;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> order_;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> sorted_;  // every record, canonically (collectPoints)
  std::vector<Vec3> scratchRelative_;                 // per record: relative velocity at its point
  std::vector<const contact::PairLaw*> scratchLaw_;   // per record: grain or wall law
  // The implicit dashpots' history (contact::normalForce, contact::tangentialForce): every
  // contact of the last applied evaluation, by canonical key; and each grain's number of
  // contacts there (the network mobility).
  struct ContactHistory {
    std::uint64_t key;
    Vec3 tangential;  // F_t on A (unit: N)
    double damping;   // the normal dashpot's part of F_n (unit: N)
  };
  std::vector<ContactHistory> history_, scratchHistory_;
  std::vector<int> contactCount_, scratchCounts_;
  long normalCalls_ = 0, tangentialCalls_ = 0;  // of the last evaluation
  contact::BodyMobility mobility_;  // of one grain, for the implicit dashpots
  EngineCounters counters_;
  StepProfile profile_{0.0, 0.0, {{{"manifolds", 0.0}, {"law", 0.0}}}};
  double lastDt_ = 0.0;
};

}  // namespace interlock::engine::bullet
