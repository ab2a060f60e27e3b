#pragma once
// The contact sub-models, by name, in one table (LAMMPS GRANULAR's composition: a normal
// spring, a normal dashpot and a tangential model, each a small kernel). A scene names one of
// each ([contact] normal and damping, [friction] model); the table says which constants each
// reads (its scene keys, units and ranges), how much per-contact history it keeps, and its own
// limit on the time step. The scene reader, the plan, the time step and the law's assembly
// (makePairLaw) all read this table: a new model is one entry here and its kernel in
// contact_law.hpp.

#include <limits>
#include <string>
#include <vector>

#include "contact/contact_law.hpp"

namespace interlock::contact {

enum class ModelKind { Normal, Damping, Tangential };

/// One constant a model reads: its scene key ([contact] for the normal and damping models,
/// [friction] for the tangential), its unit and range, and the settings field it sets.
struct ModelConstant {
  const char* key;
  const char* unit;   ///< "" for dimensionless
  double lower, upper;
  bool openLower, openUpper;
  double ContactLawSettings::*field;
  const char* meaning;
};

/// The masses a model's step limit is computed from (unit: kg): the smallest effective mass of a
/// grain-grain contact along its normal, and in its tangent plane (rotation included).
struct ContactMasses {
  double normal = 0.0;
  double tangential = 0.0;
};

/// A model's own limit on dt (unit: s): `timeScale` is its t_c (dt = t_c / n takes the smallest
/// over the scene's models), `stabilityLimit` the step beyond which its explicit part diverges
/// (an explicit [run] dt must stay below it). Both infinite for a model that sets none.
struct StepLimit {
  double timeScale = std::numeric_limits<double>::infinity();
  double stabilityLimit = std::numeric_limits<double>::infinity();
};

struct ContactModel {
  ModelKind kind;
  const char* name;
  const char* summary;
  std::vector<ModelConstant> constants;
  /// Per-contact history it keeps between steps (doubles of ContactHistory).
  int historySize;
  /// Its limit on dt for these settings and masses.
  StepLimit (*limit)(const ContactLawSettings&, const ContactMasses&);
  /// Its tangential kernel (ModelKind::Tangential only).
  TangentialKernel kernel = nullptr;
};

/// Every model, in the order the docs list them.
const std::vector<ContactModel>& contactModels();
/// The model of this kind and name; nullptr if there is none.
const ContactModel* findContactModel(ModelKind kind, const std::string& name);
/// The names of one kind, for messages and the scene reader.
std::vector<std::string> contactModelNames(ModelKind kind);
/// The three models a law's settings choose (the tangential one nullptr without [friction]).
/// Throws std::invalid_argument for a name the table lacks.
struct ChosenModels {
  const ContactModel* normal;
  const ContactModel* damping;
  const ContactModel* tangential;
};
ChosenModels chosenModels(const ContactLawSettings& settings);

/// The smallest time scale and stability limit over the chosen models.
StepLimit stepLimit(const ContactLawSettings& settings, const ContactMasses& masses);

}  // namespace interlock::contact
