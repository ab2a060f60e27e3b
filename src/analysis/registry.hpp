#pragma once
// Every observable in one table (Jolt's one dispatch table): its name (the scene's [output]
// observables spelling), the /taps columns and the per-rest-state profiles it writes with their
// units, what it needs of a rest state, and the function that computes it. The scene's check of
// [output] observables, the plan, the run file's units, `interlock run` and `interlock measure`,
// `analyze` and `compare` all iterate this table: an observable is one entry in registry.cpp
// (and its doc and test).

#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "analysis/coordination.hpp"
#include "analysis/observables.hpp"
#include "engine/engine.hpp"

namespace interlock::analysis {

/// One rest state as the observables read it (engine-neutral), and what several of them share
/// (the packing fraction, the coordination, the normal forces), computed once when first asked.
class RestState {
 public:
  struct Inputs {
    const geometry::GrainShape* shape = nullptr;
    const engine::ContainerSpec* container = nullptr;                 ///< null: the scene has none
    const std::vector<engine::GrainState>* grains = nullptr;
    const std::vector<engine::GrainState>* previous = nullptr;        ///< the last rest state's grains, or null
    const std::vector<engine::ContactRecord>* contacts = nullptr;     ///< every contact, or null
    /// Without contacts: the normal forces over m g a run recorded (interlock measure), and its C.
    const std::vector<double>* recordedForces = nullptr;
    double recordedMeanC = std::numeric_limits<double>::quiet_NaN();
    double weight = 0.0;  ///< a grain's weight m g (unit: N)
  };
  explicit RestState(const Inputs& inputs) : in_(inputs) {}
  const Inputs& inputs() const { return in_; }
  const PackingFraction& packing();
  const Coordination& coordination();
  const std::vector<double>& normalForcesOverWeight();
  /// C of this rest state: from the contacts, or the recorded one.
  double meanC();
  /// Whether this rest state has what `needs` (Needs bits) asks for.
  bool has(unsigned needs) const;

 private:
  Inputs in_;
  std::optional<PackingFraction> packing_;
  std::optional<Coordination> coordination_;
  std::optional<std::vector<double>> forces_;
};

/// What the observables give at one rest state.
struct Measured {
  std::map<std::string, double> columns;                ///< /taps values
  std::map<std::string, std::vector<double>> profiles;  ///< per-rest-state arrays (/profiles)
  // For a snapshot (written only at snapshot taps): per grain C and Z, the normal forces over
  // m g and their PDF (bins of 0.25 m g).
  std::vector<int> contacts, neighbours;
  bool forcesObserved = false;
  std::vector<double> normalForcesOverWeight, histogramEdges, histogramDensity;
};

/// What an observable needs of a rest state besides the grains and their shape. kNeedsForces:
/// the contacts, or normal forces a run recorded.
enum Needs : unsigned { kNeedsContainer = 1u, kNeedsContacts = 2u, kNeedsPrevious = 4u, kNeedsForces = 8u };

/// A quantity an observable writes: its name in the run file, its unit, what it is.
struct Quantity {
  const char* name;
  const char* unit;
  const char* meaning;
  bool table = false;  ///< a column of `analyze`'s per-tap table and of `compare`'s rows
};

struct Observable {
  const char* name;
  const char* summary;
  unsigned needs;
  std::vector<Quantity> columns;   ///< the /taps columns it writes (one value per rest state)
  std::vector<Quantity> profiles;  ///< the arrays it writes per rest state (/profiles/<name>)
  /// Compute it at `state` into `out`. Absent inputs it needs (no previous rest state, no
  /// contacts and none recorded) leave its quantities out or NaN, as its entry says.
  void (*measure)(RestState& state, Measured& out);
};

/// Every observable, in the order they are measured and documented.
const std::vector<Observable>& observables();
const Observable* findObservable(const std::string& name);
/// Their names, for the scene reader and messages.
std::vector<std::string> observableNames();
/// The /taps columns the tables show (Quantity::table), in the registry's order.
std::vector<std::string> tableColumns();
/// The unit of a /taps column or profile some observable writes; nullopt if none does.
std::optional<std::string> observedUnit(const std::string& quantity);

/// The observables `names` lists, measured at `state` in the table's order. `skipUnmet`: leave
/// out those whose needs the state lacks (`interlock measure` on snapshots: no contacts, maybe no
/// previous snapshot) instead of measuring them as absent (NaN).
Measured measureObservables(const std::vector<std::string>& names, RestState& state, bool skipUnmet = false);

}  // namespace interlock::analysis
