#pragma once
// The custom soft-sphere DEM: rigid clumps of spheres, the shared contact law, an analytic
// container. It is the reference the Bullet engine is validated against.
//
// Step (velocity Verlet, forces from the previous step):
//   1. kick    v += (F/m + g) dt/2,  L += T dt/2           (L: world angular momentum)
//   2. drift   x += v dt;  free-rotor rotation of q by dt   (DLM splitting, below)
//   3. collide child positions; rebuild the child-pair Verlet list if a child may have moved
//      more than (skin - window reach)/2 (a bound per grain: its shift and turn)
//   4. forces  the contact law on every child pair and child-wall pair, summed per grain;
//              velocities in the dashpots are extrapolated to t + dt with the old forces
//   5. kick    v += (F/m + g) dt/2,  L += T dt/2
//
// Why these schemes: velocity Verlet is second order and time-reversible for position-
// dependent forces; the contact law itself (the impulse window, γ_n for the step, the implicit
// dashpots: src/contact/contact_law.hpp) makes the restitution right at any phase of a
// contact's onset and keeps a resting pile a stable state of the step. For the
// rotation, the free-rotor splitting of Dullweber, Leimkuhler & McLachlan (1997) rotates about
// the body's principal axes in the sequence x(h/2) y(h/2) z(h) y(h/2) x(h/2): it is second
// order, symplectic and correct for any inertia tensor, and keeps |L| exactly. For an
// isotropic body (every grain of this family) ω = L/I is constant between kicks and the
// rotation by |ω| dt about ω is exact, so that case skips the splitting. An Euler update of ω with an ad-hoc gyroscopic term
// (what Bullet and many DEM codes do) is first order for anisotropic bodies.
//
// Determinism: the pair pass writes each pair's force into its own slot; a second pass sums
// the slots of each grain in a fixed order (pair order). On one thread the pair pass adds each
// force to its grains' sums as it goes, in the same pair order, and the second pass only adds
// the walls. The result is the same bits for every thread count (test TwoThreadsGiveTheSameBitsAsOne),
// which is what lets the engine change the count while it runs (engine/thread_choice.hpp).

#include <array>
#include <vector>

#include "contact/collision.hpp"
#include "engine/engine.hpp"
#include "engine/thread_choice.hpp"

namespace interlock::engine {

class DemEngine final : public Engine {
 public:
  explicit DemEngine(const WorldSpec& spec);

  std::string name() const override { return "dem"; }
  void step(double dt) override;
  double time() const override { return time_; }
  void setTime(double time) override { time_ = time; }
  std::size_t grainCount() const override { return position_.size(); }
  GrainState grain(std::size_t index) const override;
  void setGrains(const std::vector<GrainState>& grains) override;
  std::vector<double> saveState() const override;
  void restoreState(const std::vector<double>& state) override;
  void setContainerDrive(ContainerDrive drive) override;
  ContainerPose containerPose() const override { return pose_; }
  void forEachContact(const std::function<void(const ContactRecord&)>& visit) const override;
  DeepestContact deepestContact() const override { return deepest_; }
  EngineCounters counters() const override;
  StepProfile profile() const override { return profile_; }

  /// Candidate child pairs in the current Verlet list (for tests and benchmarks).
  std::size_t candidatePairs() const { return pairs_.size(); }

 private:
  struct ChildPair {
    int a = 0, b = 0;  // global child indices, a < b, different grains
  };
  struct PairResult {
    contact::Touch touch;       // overlap, normal (from b or the wall to a), point
    Vec3 tangential = Vec3::Zero();  // on the grain of child a
    double normalForce = 0.0;
    contact::ContactHistory history;  // what the law carries to the next step (opaque here)
  };

  // The contact's force on the grain of child a (or the grain at the wall), from its parts:
  // computed where it is summed rather than stored, so that a slot stays 120 bytes.
  static Vec3 force(const PairResult& r) { return r.normalForce * r.touch.normal + r.tangential; }
  static ContactRecord toRecord(const PairResult& r, int grainA, int childA, int grainB, int childB);
  void updateChildPositions();
  void placeChildren(std::size_t grain);
  void rebuildNeighbourList();
  void computeForces(double dt);  // pairPass, grainPass, findDeepest
  long pairPass(double dt);
  long grainPass(double dt);
  void findDeepest();
  // The shared law (contact::evaluate) on one contact whose touch is set; `contacts` the summed
  // contact counts of its bodies. False if the impulse window does not reach it (no force).
  bool applyLaw(const contact::PairLaw& law, const Vec3& relative, double contacts, bool wasActive, double dt,
                PairResult& r) const;
  void rotateFreely(std::size_t grain, double dt);
  void refreshAngularVelocity(std::size_t grain);
  void kick(std::size_t grain, double halfDt);
  void predictVelocity(std::size_t grain, double halfDt);

  // Shape, in the principal frame.
  int childrenPerGrain_ = 1;
  std::vector<Vec3> bodyChildren_;
  std::vector<double> childRadius_;
  double skin_ = 0.0;
  Vec3 principalInertia_ = Vec3::Ones();
  Quat principalToBody_ = Quat::Identity();
  contact::BodyMobility mobility_;  // of one grain, for the implicit dashpots
  bool isotropic_ = false;  // every grain of the paper's family: exact free rotation
  double isotropicInverseInertia_ = 1.0;  // 3 / trace(I) when isotropic_: ω = L / I
  double boundingRadius_ = 0.0;           // max |c| + r over the children

  contact::StepLaws laws_;  // grain-grain and grain-wall, for the step being taken
  std::optional<ContainerSpec> container_;
  Vec3 gravity_ = Vec3::Zero();
  ContainerDrive drive_;
  ContainerPose pose_;
  ThreadChoice threads_{1, false};  // how many threads this step uses

  // Contacts per grain at the last force evaluation (pairs and walls): the network mobility
  // of the implicit dashpots (contact::normalForce, contact::tangentialForce) uses them at the next.
  std::vector<int> contactCount_;
  // How far apart two children can be and still meet this step's impulse window (unit: m):
  // contact::windowReach of the fastest closing speed, set by step() before the forces.
  double closingReach_ = 0.0;

  // Hot state, one entry per grain. q_ is the principal frame's orientation.
  std::vector<Vec3> position_, velocity_, angularMomentum_, angularVelocity_, force_, torque_;
  std::vector<Quat> orientation_;
  std::vector<Vec3> predictedVelocity_, predictedAngularVelocity_;  // at t + dt, for the dashpots
  std::vector<Vec3> childWorld_;
  // Each grain's position and orientation when the neighbour list was built: its children have
  // moved since by at most |Δx| + 2 |Δq| childOffset_ (step()), read at 56 bytes a grain
  // instead of the children's 360.
  std::vector<Vec3> positionAtBuild_;
  std::vector<Quat> orientationAtBuild_;
  double childOffset_ = 0.0;  // the shape's maxChildOffset: max |c| over the children's centres (unit: m)
  std::vector<double> worldChildRadius_;  // radius of every child (no index arithmetic in the pair pass)

  // Neighbour list and per-pair results; per-grain CSR of (pair << 1 | side).
  std::vector<ChildPair> pairs_;
  std::vector<PairResult> pairResults_;
  std::vector<unsigned char> pairActive_;  // 1 if the pair had a force in the last evaluation
  // PairResult::history of an active pair (and wall entry) is what the law starts the next
  // step from; it survives neighbour-list rebuilds.
  std::vector<int> grainPairStart_, grainPairEntries_;
  // One thread: the pair forces, torques and contact counts per grain, summed by pairPass.
  std::vector<Vec3> pairForce_, pairTorque_;
  std::vector<int> pairContacts_;
  // Wall contacts per child and wall (cylinder, floor, lid); a grain whose bounding sphere
  // clears every wall (nearWall_ = 0) has none and its children's entries are not touched.
  std::vector<std::array<PairResult, 3>> wallResults_;
  // 1 if the entry had a force in the last evaluation (as pairActive_ for pairs): a grain by a
  // wall tests its children's flags every step, and only a contact touches its 120-byte result.
  std::vector<std::array<unsigned char, 3>> wallActive_;
  std::vector<unsigned char> nearWall_;

  // Per-thread deepest contact of the last force evaluation (scratch, reused every step).
  struct alignas(64) ThreadDeepest {  // one cache line each: no false sharing between threads
    double overlap = 0.0;
    long index = -1;
  };
  std::vector<ThreadDeepest> deepestPair_, deepestWall_;

  double time_ = 0.0;
  DeepestContact deepest_;
  EngineCounters counters_;
  StepProfile profile_{0.0, 0.0, {{{"pair pass", 0.0}, {"grain pass", 0.0}}}};
};

}  // namespace interlock::engine
