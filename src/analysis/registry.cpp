#include "analysis/registry.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace interlock::analysis {

const PackingFraction& RestState::packing() {
  if (!packing_) packing_ = packingFraction(*in_.shape, *in_.grains, *in_.container);
  return *packing_;
}

const Coordination& RestState::coordination() {
  if (!coordination_) coordination_ = analysis::coordination(in_.grains->size(), *in_.contacts);
  return *coordination_;
}

const std::vector<double>& RestState::normalForcesOverWeight() {
  if (!forces_) forces_ = in_.contacts ? analysis::normalForcesOverWeight(*in_.contacts, in_.weight) : *in_.recordedForces;
  return *forces_;
}

double RestState::meanC() { return in_.contacts ? coordination().meanC : in_.recordedMeanC; }

bool RestState::has(unsigned needs) const {
  if ((needs & kNeedsContainer) && !in_.container) return false;
  if ((needs & kNeedsContacts) && !in_.contacts) return false;
  if ((needs & kNeedsPrevious) && !in_.previous) return false;
  if ((needs & kNeedsForces) && !in_.contacts && !in_.recordedForces) return false;
  return true;
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// η (paper Sec. I) and the free surface it is taken below (observables.hpp, packingFraction).
void measureEta(RestState& s, Measured& out) {
  out.columns["eta"] = s.packing().eta;
  out.columns["surface_height"] = s.packing().surfaceHeight;
}

// η in a core cylinder away from the walls, floor and surface (bulkPackingFraction).
void measureEtaBulk(RestState& s, Measured& out) {
  const RestState::Inputs& in = s.inputs();
  const BulkPackingFraction b = bulkPackingFraction(*in.shape, *in.grains, *in.container, s.packing().surfaceHeight);
  out.columns["eta_bulk"] = b.eta;
  out.columns["eta_bulk_error"] = b.standardError;
}

// The per-grain counts a snapshot keeps (Z and C share them).
void keepCounts(RestState& s, Measured& out) {
  out.contacts = s.coordination().contacts;
  out.neighbours = s.coordination().neighbours;
}

// Z (paper Sec. III): the neighbours a grain touches, with the rattlers and wall contacts beside it.
void measureZ(RestState& s, Measured& out) {
  const Coordination& c = s.coordination();
  out.columns["Z"] = c.meanZ;
  out.columns["rattler_fraction"] = c.rattlerFraction;
  out.columns["wall_contacts"] = c.meanWallContacts;
  keepCounts(s, out);
}

// C (paper Sec. III): every child contact a grain has with other grains.
void measureC(RestState& s, Measured& out) {
  out.columns["C"] = s.coordination().meanC;
  keepCounts(s, out);
}

// μr (paper eq. 5): the mean rotation angle since the last rest state (NaN at the first).
void measureMuR(RestState& s, Measured& out) {
  const RestState::Inputs& in = s.inputs();
  out.columns["mu_r"] = in.previous ? rotationalMobility(*in.previous, *in.grains) : kNaN;
}

// The normal forces' exponential tail (paper eq. 7): λ, the mean force, C/λ, and the PDF.
void measureForces(RestState& s, Measured& out) {
  const std::vector<double>& forces = s.normalForcesOverWeight();
  const double lambda = exponentialRate(forces);
  out.columns["lambda"] = lambda;
  out.columns["mean_force_over_mg"] = 1.0 / lambda;
  const double meanC = s.meanC();
  if (!std::isnan(meanC)) out.columns["C_over_lambda"] = meanC / lambda;
  out.forcesObserved = true;
  out.normalForcesOverWeight = forces;
  std::tie(out.histogramEdges, out.histogramDensity) = histogram(forces, 0.25);
}

// The solid fraction's vertical profile: φ(z) in horizontal slices one diameter D thick, from
// the floor up to the free surface z_s (the last slice the one that holds it), each child
// sphere's exact share of a slice (solidFractionProfile). Below z_s it is what η averages; its
// first slices show the floor's layering, its last the surface's roughness.
void measureEtaProfile(RestState& s, Measured& out) {
  const RestState::Inputs& in = s.inputs();
  const double slab = in.shape->diameter;
  const auto slabs = static_cast<std::size_t>(std::max(1.0, std::ceil(s.packing().surfaceHeight / slab)));
  out.profiles["eta_profile"] =
      solidFractionProfile(*in.shape, *in.grains, in.container->radius, in.container->floorZ, slab, slabs);
}

}  // namespace

const std::vector<Observable>& observables() {
  static const std::vector<Observable> table = {
      {"eta", "packing fraction below the free surface (paper Sec. I)", kNeedsContainer,
       {{"eta", "1", "grain volume over pi R_c^2 (z_s - z_floor)", true},
        {"surface_height", "m", "z_s: where the solid fraction falls to half its bulk value"}},
       {},
       &measureEta},
      {"eta_bulk", "packing fraction in a core cylinder 2 D from the walls, floor and surface", kNeedsContainer,
       {{"eta_bulk", "1", "solid fraction of the core cylinder (point sampling)", true},
        {"eta_bulk_error", "1", "its binomial sampling error"}},
       {},
       &measureEtaBulk},
      {"Z", "neighbours touched per grain (paper Sec. III)", kNeedsContacts,
       {{"Z", "1", "mean neighbours touched, rattlers included", true},
        {"rattler_fraction", "1", "grains with no grain-grain contact"},
        {"wall_contacts", "1", "child-wall contacts per grain"}},
       {},
       &measureZ},
      {"C", "contacts per grain (paper Sec. III)", kNeedsContacts, {{"C", "1", "mean child contacts with other grains", true}},
       {}, &measureC},
      {"mu_r", "rotational mobility since the last rest state (paper eq. 5)", kNeedsPrevious,
       {{"mu_r", "rad", "mean rotation angle of the grains since the last rest state", true}}, {}, &measureMuR},
      {"forces", "grain-grain normal forces (paper eq. 7)", kNeedsForces,
       {{"lambda", "1/(m g)", "rate of the exponential fit of the force PDF", true},
        {"mean_force_over_mg", "m g", "mean normal force, 1/lambda"},
        {"C_over_lambda", "m g", "C / lambda", true}},
       {},
       &measureForces},
      {"eta_profile", "solid fraction in horizontal slices one diameter thick, floor to surface", kNeedsContainer,
       {},
       {{"eta_profile", "1", "phi(z) of slice k, z from floor + k D to floor + (k + 1) D, up to the free surface"}},
       &measureEtaProfile},
  };
  return table;
}

const Observable* findObservable(const std::string& name) {
  for (const Observable& o : observables())
    if (name == o.name) return &o;
  return nullptr;
}

std::vector<std::string> observableNames() {
  std::vector<std::string> names;
  for (const Observable& o : observables()) names.emplace_back(o.name);
  return names;
}

std::vector<std::string> tableColumns() {
  std::vector<std::string> names;
  for (const Observable& o : observables())
    for (const Quantity& q : o.columns)
      if (q.table) names.emplace_back(q.name);
  return names;
}

std::optional<std::string> observedUnit(const std::string& quantity) {
  for (const Observable& o : observables()) {
    for (const Quantity& q : o.columns)
      if (quantity == q.name) return std::string(q.unit);
    for (const Quantity& q : o.profiles)
      if (quantity == q.name) return std::string(q.unit);
  }
  return std::nullopt;
}

Measured measureObservables(const std::vector<std::string>& names, RestState& state, bool skipUnmet) {
  Measured out;
  for (const Observable& o : observables()) {
    if (std::find(names.begin(), names.end(), o.name) == names.end()) continue;
    // A container is needed even to measure an observable as absent (there is no η without one).
    if ((skipUnmet || (o.needs & kNeedsContainer)) && !state.has(o.needs)) continue;
    o.measure(state, out);
  }
  return out;
}

}  // namespace interlock::analysis
