#pragma once
// One HDF5 file per run (layout: docs/output.md), written whole to FILE.tmp and renamed over
// FILE after every rest state: a kill at any instant leaves the previous complete file, never
// a half-written one. The file also holds the checkpoint that `interlock run --resume` reads.

#include <cstdint>
#include <array>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/types.hpp"

namespace interlock::io {

struct Snapshot {
  long tap = 0;
  std::vector<engine::GrainState> grains;
  bool forcesObserved = false;
  std::vector<double> normalForcesOverWeight;  ///< grain-grain contacts, F_n / (m g), if forcesObserved
  /// Their PDF (analysis::histogram, bins of 0.25 mg), computed by the runner: io only writes it.
  std::vector<double> histogramEdges, histogramDensity;
  /// C and Z of each grain at this rest state (if Z or C is observed; empty otherwise).
  std::vector<int> contacts, neighbours;
  /// With RunRecord::childSpheres, the view of the XDMF file: every child sphere's world centre
  /// (grain-major, the grain's children in /grain order) and each grain's body axes in the world
  /// frame, computed by the runner (analysis::childView); io writes and reads them back.
  std::vector<engine::Vec3> childPositions;
  std::array<std::vector<engine::Vec3>, 3> axes;
};

struct Trajectory {
  std::vector<double> time;                              ///< (unit: s)
  std::vector<std::vector<engine::GrainState>> samples;  ///< samples × grains
};

/// What a resumed run needs to continue bit for bit: after a rest state, or, during the fill,
/// the engine mid-relaxation with the relaxation's cursor (stored with checksums, so that a
/// damaged checkpoint is reported as damaged).
struct Checkpoint {
  std::vector<double> engineState;                ///< Engine::saveState()
  long tapsDone = 0;
  long steps = 0;
  std::vector<engine::GrainState> lastRest;       ///< for μr of the next tap
  bool inFill = false;        ///< saved during the fill: no rest state yet
  double relaxStart = 0.0;    ///< the fill's relaxation cursor, if inFill (unit: s)
  double restSince = -1.0;    ///< (unit: s)
  double wallSeconds = 0.0;   ///< wall time spent so far, if inFill (unit: s)
  double maxSpeed = 0.0;      ///< the fill's fastest material point so far, if inFill (unit: m/s)
};

/// A run file could not be written (disk full, I/O error): the previous file is left as it was.
class WriteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RunRecord {
  // Root attributes.
  std::string sceneText, sceneFile, engine, version, effects;
  /// The run file and tap a run started from (`interlock run --from`), or "" for a fill.
  std::string startedFrom;
  /// One line per resume: "tap K: VERSION" (the program that continued after rest state K),
  /// so the file says which build ran which taps ("" if never resumed).
  std::string resumes;
  /// The command line's scene overrides ("section.key=value", in order), one per line.
  std::string overrides;
  std::uint64_t seed = 0;
  double dt = 0.0;
  long threads = 1;
  bool complete = false;
  // /grain and /container.
  std::vector<engine::Vec3> childCenters;
  std::vector<double> childRadii;
  double mass = 0.0;
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  double sphericity = 1.0, diameter = 0.0;
  std::optional<engine::ContainerSpec> container;
  /// Write every snapshot's child spheres (child_position, child_radius, child_grain) and axes
  /// for the XDMF view (Snapshot::childPositions, axes: a snapshot without them is a
  /// std::logic_error); they follow from the grains and /grain, so compact runs leave them out.
  bool childSpheres = true;
  // /taps/<name>: one value per rest state, index 0 = after the fill. Names in insertion order.
  std::vector<std::string> tapNames;
  std::map<std::string, std::vector<double>> taps;
  /// /profiles/<name>: an array per rest state (analysis/registry.hpp: eta_profile), stored as
  /// one row per rest state, NaN beyond a row's own length; read back without that padding. A
  /// rest state measured before the profile existed (or without it) has an empty row.
  std::map<std::string, std::vector<std::vector<double>>> profiles;
  std::vector<Snapshot> snapshots;
  Trajectory trajectory;
  std::optional<Checkpoint> checkpoint;
  /// Why the checkpoint could not be read (its checksum or structure does not verify), or "";
  /// the rest states and snapshots still read, but the run cannot be resumed.
  std::string checkpointDamage;
  /// After a numerical instability: the last state that passed the guard, and the message.
  /// Datasets (outside the checkpoint) whose checksum failed when the file was read: their values
  /// read as NaN (integers as -1). `analyze` warns, `--resume` and `measure` refuse the file.
  std::vector<std::string> damaged;
  std::optional<Snapshot> lastGood;
  double lastGoodTime = 0.0;
  std::string failure;

  /// Append one rest state's values (a name never seen before starts a new column).
  void addTap(const std::map<std::string, double>& values,
              const std::map<std::string, std::vector<double>>& rowProfiles = {});
  std::size_t tapCount() const;
};

/// The unit of a dataset of the run file, by its name (a /taps column or an array of a group):
/// "m", "s", "1" for a pure number, "m g" for a force in grain weights, … Every dataset is
/// written with it as its `units` attribute. Throws std::logic_error for a name without one.
std::string unitsOf(const std::string& name);

/// Write `record` to `path` atomically: path.tmp is written, flushed, closed and synced with
/// every error checked, and renamed over `path` only then; the XDMF file follows. Throws
/// WriteError (path untouched, path.tmp removed) on any failure.
void writeRun(const std::string& path, const RunRecord& record);
/// Read a run file back (for --resume and `interlock analyze`). Throws std::runtime_error.
RunRecord readRun(const std::string& path);

/// Whether `path` is an HDF5 file with an interlock run's root attributes (what `run --force`
/// may replace).
bool isRunFile(const std::string& path);

}  // namespace interlock::io
