#pragma once
// One small interface that both engines implement (custom DEM, Bullet). Analysis, output and
// the protocol use only this: they never know which engine produced a state.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "contact/contact_law.hpp"
#include "contact/models.hpp"
#include "engine/types.hpp"
#include "geometry/grain.hpp"

namespace interlock::engine {

/// Vertical displacement and velocity of the container at a time (kinematic drive).
struct ContainerPose {
  double offset = 0.0;    ///< (unit: m)
  double velocity = 0.0;  ///< (unit: m/s)
};
using ContainerDrive = std::function<ContainerPose(double time)>;

/// Everything an engine is built from. Absent optionals are effects the scene did not ask
/// for: the engine does not construct them (no wall object, no gravity); without friction the
/// law's tangential model is "none" (law.tangential).
struct WorldSpec {
  geometry::GrainShape shape;
  double density = 2500.0;              ///< (unit: kg/m³)
  std::vector<GrainState> grains;
  std::optional<ContainerSpec> container;
  std::optional<Vec3> gravity;          ///< (unit: m/s²)
  contact::ContactLawSettings law;
  int threads = 1;                      ///< worker threads, the most a step uses (results do not depend on it)
  /// Time the step on all the threads and on one while running, and use the faster
  /// (engine/thread_choice.hpp); false: always all of them (benchmarks, tests).
  bool adaptiveThreads = false;
  /// Verlet skin of the neighbour list in units of the small-sphere radius (dimensionless).
  double verletSkin = 0.1;
};

/// The deepest contact of the last force evaluation (overlap 0 and grainA −1 if none).
struct DeepestContact {
  double overlap = 0.0;  ///< (unit: m)
  int grainA = -1, grainB = 0, childA = 0, childB = 0;
};

/// What an engine constructed and did, for the "effects" tests and the run log.
struct EngineCounters {
  int wallObjects = 0;          ///< wall surfaces constructed (cylinder, floor, lid)
  bool gravity = false;         ///< a gravity field was constructed
  bool drive = false;           ///< a container drive is attached
  long normalKernelCalls = 0;      ///< contacts the normal law gave a force (the window reached them)
  long tangentialKernelCalls = 0;
  long steps = 0;
  long neighbourRebuilds = 0;
  long stepsOnFewerThreads = 0;  ///< steps the adaptive choice ran on fewer threads than WorldSpec::threads
  long threadSwitches = 0;       ///< times it changed to the other setting
};

/// Wall-clock seconds spent per phase since construction. The three phases (broadphase,
/// contacts, integration) mean the same in every engine; `contactParts` splits contacts in the
/// engine's own terms.
struct StepProfile {
  /// Finding candidate pairs: the DEM's neighbour-list rebuilds; Bullet's AABB update and pair cache.
  double broadphase = 0.0;
  /// Moving the grains with those forces: kicks, drifts, rotations, child placement (and
  /// Bullet's solver, which applies the velocity update).
  double integration = 0.0;
  struct Part {
    const char* name = "";
    double seconds = 0.0;
  };
  /// The contacts phase in the engine's own two passes (names given by the engine).
  std::array<Part, 2> contactParts{};
  /// From the candidate pairs to every grain's force and torque: contact detection, the law on
  /// pairs and walls, the sums onto the grains.
  double contacts() const { return contactParts[0].seconds + contactParts[1].seconds; }
};

class Engine {
 public:
  virtual ~Engine() = default;
  virtual std::string name() const = 0;

  /// Advance the world by dt (unit: s).
  virtual void step(double dt) = 0;
  virtual double time() const = 0;
  /// Reset the clock (resume from a checkpoint).
  virtual void setTime(double time) = 0;

  virtual std::size_t grainCount() const = 0;
  virtual GrainState grain(std::size_t index) const = 0;
  /// grain(i) of every grain, in order (valid until the engine's next call): what a per-step
  /// reader of the whole pile (the rest test) uses. The default calls grain(i); an engine may have
  /// them ready from its step, computed on its threads (the same values, bit for bit).
  virtual const std::vector<GrainState>& grains() const {
    grainStates_.resize(grainCount());
    for (std::size_t i = 0; i < grainStates_.size(); ++i) grainStates_[i] = grain(i);
    return grainStates_;
  }
  /// Replace every grain's state (resume, tests); contacts are recomputed.
  virtual void setGrains(const std::vector<GrainState>& grains) = 0;

  /// The engine's complete dynamic state, bit for bit (including the previous step's forces
  /// that the next step uses), as an opaque vector: a checkpoint restored with restoreState
  /// continues exactly as the uninterrupted run would.
  virtual std::vector<double> saveState() const = 0;
  virtual void restoreState(const std::vector<double>& state) = 0;

  /// Attach (or, with an empty function, detach) the container's kinematic drive.
  virtual void setContainerDrive(ContainerDrive drive) = 0;
  virtual ContainerPose containerPose() const = 0;

  /// Make forEachContact and deepestContact describe the current positions. After a step the
  /// DEM's already do (its forces are evaluated at the new positions); Bullet's manifolds are
  /// those of the positions before the step, and it runs collision detection once more.
  virtual void refreshContacts() {}

  /// Visit every contact with real overlap of the last force evaluation, in a deterministic
  /// order. Precondition: refreshContacts() since the last step (Bullet throws std::logic_error otherwise).
  virtual void forEachContact(const std::function<void(const ContactRecord&)>& visit) const = 0;

  /// The deepest contact of the last force evaluation (the step's, or the refresh's).
  virtual DeepestContact deepestContact() const = 0;

  virtual EngineCounters counters() const = 0;
  virtual StepProfile profile() const = 0;

  double grainMass() const { return mass_; }

 protected:
  double mass_ = 0.0;
  mutable std::vector<GrainState> grainStates_;  // grains()
};

/// Engine names accepted by makeEngine.
std::vector<std::string> engineNames();
/// Build the engine called `name` ("dem" or "bullet") from `spec`. Throws std::invalid_argument.
std::unique_ptr<Engine> makeEngine(const std::string& name, const WorldSpec& spec);

/// Principal axes (columns, a proper rotation from the principal to the body frame) and
/// principal moments (unit: kg m²) of a grain of mass `mass` (unit: kg).
struct PrincipalFrame {
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Vec3 moments = Vec3::Ones();
};
PrincipalFrame principalFrame(const geometry::GrainShape& shape, double mass);

/// A rigid body's free (torque-free) rotation over dt, shared by both engines. `q` rotates the
/// principal frame into the world, `angularMomentum` L (world frame, unit: kg m²/s) is conserved,
/// `principalMoments` (unit: kg m²). Isotropic bodies (every grain of the paper's family):
/// the exact rotation by |ω| dt about ω = L/I. Otherwise the splitting of Dullweber,
/// Leimkuhler & McLachlan (1997), x(h/2) y(h/2) z(h) y(h/2) x(h/2) about the principal axes:
/// second order, symplectic, |L| kept exactly, correct for any inertia tensor. An Euler update
/// of ω with a gyroscopic term (Bullet's, and many DEM codes') is first order.
Quat rotateFreely(const Quat& q, const Vec3& angularMomentum, const Vec3& principalMoments, bool isotropic, double dt);

/// Time step of dt = t / fraction for this world (unit: s), t = stepTimeScale(spec).
double stableTimeStep(const WorldSpec& spec, double fraction);
/// The normal contact time t_c of the smallest effective mass an off-centre grain-grain contact
/// can have (contact::smallestEffectiveMass) (unit: s).
double criticalContactTime(const WorldSpec& spec);
/// The time scale t of dt = t / n (unit: s): the smallest over the law's models
/// (contact::stepLimit), t_c unless a model is stiffer (a tangential spring can be).
double stepTimeScale(const WorldSpec& spec);
/// The masses the contact models' limits on dt are computed from.
contact::ContactMasses contactMasses(const WorldSpec& spec);

/// The smallest effective mass of a grain-grain contact, off-centre (unit: kg): the mass both
/// the normal and the tangential law see in the stiffest case.
double smallestPairMass(const WorldSpec& spec);

}  // namespace interlock::engine
