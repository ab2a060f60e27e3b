#include "contact/models.hpp"

#include <cmath>
#include <stdexcept>

namespace interlock::contact {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Hooke's spring with the dashpot chosen beside it: its time scale is the paper's contact time
// t_c of the smallest effective mass (contactTime; ε = 1 without a dashpot), its stability limit
// the undamped leapfrog's 2 sqrt(m/k_n).
StepLimit hookeLimit(const ContactLawSettings& s, const ContactMasses& m) {
  return {contactTime(m.normal, s), 2.0 * std::sqrt(m.normal / s.normalStiffness)};
}

StepLimit noLimit(const ContactLawSettings&, const ContactMasses&) { return {}; }

// The tangential spring on the smallest tangential effective mass m_t, with its explicit
// dashpot: the damped oscillator's leapfrog is stable for ω dt < 2 (sqrt(1 + ζ²) - ζ),
// ω = sqrt(k_s/m_t), ζ = γ_t / (2 m_t ω). Its time scale is π/2 of that limit (π/ω undamped:
// the half period, as t_c is the normal spring's), so dt = t/n with the scene's n >= 2 keeps
// the limit.
StepLimit springLimit(const ContactLawSettings& s, const ContactMasses& m) {
  const double omega = std::sqrt(s.springStiffness / m.tangential);
  const double zeta = s.springDamping / (2.0 * m.tangential * omega);
  const double limit = 2.0 * (std::sqrt(1.0 + zeta * zeta) - zeta) / omega;
  return {0.5 * M_PI * limit, limit};
}

const ModelConstant kFrictionCoefficient{"coefficient", "", 0.0, kInfinity, false, true,
                                         &ContactLawSettings::friction, "the Coulomb bound mu of |F_t| / |F_n|"};

}  // namespace

const std::vector<ContactModel>& contactModels() {
  static const std::vector<ContactModel> table = {
      {ModelKind::Normal, "hooke", "linear spring F_n = k_n delta (eq. 1)",
       {{"normal_stiffness", "N/m", 0.0, kInfinity, true, true, &ContactLawSettings::normalStiffness,
         "the stiffness k_n"}},
       0, &hookeLimit},
      {ModelKind::Damping, "restitution",
       "dashpot gamma_n dDelta/dt whose central collision rebounds with the restitution (eq. 2), implicit",
       {{"restitution", "", 0.0, 1.0, true, false, &ContactLawSettings::restitution,
         "the restitution epsilon of a central collision"}},
       1, &noLimit},
      {ModelKind::Damping, "none", "no normal dashpot: elastic contacts", {}, 0, &noLimit},
      {ModelKind::Tangential, "viscous", "F_t = -k_t v_t bounded by mu |F_n| (eq. 3), implicit",
       {kFrictionCoefficient,
        {"tangential_damping", "N s/m", 0.0, kInfinity, false, true, &ContactLawSettings::tangentialDamping,
         "the viscous constant k_t"}},
       3, &noLimit, &viscousTangentialForce},
      {ModelKind::Tangential, "spring",
       "Cundall-Strack: F_t = -k_s xi - gamma_t v_t, Coulomb slip at mu |F_n|, xi turned with the contact",
       {kFrictionCoefficient,
        {"stiffness", "N/m", 0.0, kInfinity, true, true, &ContactLawSettings::springStiffness, "the stiffness k_s"},
        {"damping", "N s/m", 0.0, kInfinity, false, true, &ContactLawSettings::springDamping,
         "the dashpot gamma_t beside the spring"}},
       3, &springLimit, &springTangentialKernel},
  };
  return table;
}

const ContactModel* findContactModel(ModelKind kind, const std::string& name) {
  for (const ContactModel& m : contactModels())
    if (m.kind == kind && name == m.name) return &m;
  return nullptr;
}

std::vector<std::string> contactModelNames(ModelKind kind) {
  std::vector<std::string> names;
  for (const ContactModel& m : contactModels())
    if (m.kind == kind) names.emplace_back(m.name);
  return names;
}

ChosenModels chosenModels(const ContactLawSettings& s) {
  auto find = [](ModelKind kind, const std::string& name, const char* what) {
    const ContactModel* m = findContactModel(kind, name);
    if (!m) throw std::invalid_argument(std::string("contact law: no ") + what + " model '" + name + "'");
    return m;
  };
  ChosenModels c{find(ModelKind::Normal, s.normalModel, "normal"), find(ModelKind::Damping, s.dampingModel, "damping"),
                 s.tangential ? find(ModelKind::Tangential, s.tangentialModel, "tangential") : nullptr};
  const int history = c.normal->historySize + c.damping->historySize + (c.tangential ? c.tangential->historySize : 0);
  if (history > kHistoryCapacity)
    throw std::logic_error("contact law: the models keep " + std::to_string(history) +
                           " history values, more than kHistoryCapacity");
  return c;
}

StepLimit stepLimit(const ContactLawSettings& s, const ContactMasses& masses) {
  const ChosenModels c = chosenModels(s);
  StepLimit out;
  for (const ContactModel* m : {c.normal, c.damping, c.tangential}) {
    if (!m) continue;
    const StepLimit l = m->limit(s, masses);
    out.timeScale = std::min(out.timeScale, l.timeScale);
    out.stabilityLimit = std::min(out.stabilityLimit, l.stabilityLimit);
  }
  return out;
}

}  // namespace interlock::contact
