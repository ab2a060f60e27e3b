#include "scene/scene.hpp"

#include <toml.hpp>

#include "analysis/registry.hpp"
#include "contact/models.hpp"
#include "scene/spheres_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

namespace interlock::scene {
namespace {

using Value = toml::basic_value<toml::discard_comments, std::map, std::vector>;

// toml11's messages span several lines (a code excerpt); ours are one line.
std::string firstLine(const std::string& text) {
  std::string line = text.substr(0, text.find('\n'));
  const std::string prefix = "[error] ";
  if (line.rfind(prefix, 0) == 0) line = line.substr(prefix.size());
  return line;
}

std::string where(const Value& v) {
  const toml::source_location loc = v.location();
  return loc.file_name() + ":" + std::to_string(loc.line());
}

std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

std::string suggestion(const std::string& key, const std::vector<std::string>& known) {
  std::string best;
  std::size_t bestDistance = 3;  // suggest only close matches (at most 2 edits)
  for (const std::string& k : known) {
    const std::size_t d = editDistance(key, k);
    if (d < bestDistance) {
      bestDistance = d;
      best = k;
    }
  }
  return best.empty() ? "" : " (did you mean '" + best + "'?)";
}

std::string joined(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

// While a scene is read: every key's resolved value (given or default), "section.key = value"
// in the order read, for Scene::canonical.
thread_local std::vector<std::string>* gResolved = nullptr;

std::string resolvedNumber(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", x);
  return buffer;
}

/// Reads one section, checking each key's type and range and, at the end, that no key is unknown.
class SectionReader {
 public:
  SectionReader(const Value& table, std::string section) : table_(table), section_(std::move(section)) {}

  ~SectionReader() noexcept(false) {
    if (std::uncaught_exceptions() > 0) return;
    for (const auto& [key, value] : table_.as_table()) {
      if (std::find(known_.begin(), known_.end(), key) == known_.end()) {
        const auto note = elsewhere_.find(key);
        if (note != elsewhere_.end())
          throw SceneError(where(value) + ": [" + section_ + "] " + key + ": " + note->second);
        throw SceneError(where(value) + ": [" + section_ + "] unknown key '" + key + "'" + suggestion(key, known_) +
                         "; known keys: " + joined(known_));
      }
    }
  }

  /// A real number in [lo, hi] (open at the ends named open*). Integers are accepted.
  void real(const std::string& key, double& out, double lo, double hi, const std::string& unit,
            bool openLo = false, bool openHi = false) {
    known_.push_back(key);
    const Value* v = find(key);
    if (!v) {
      if (!optional_) resolve(key, resolvedNumber(out));
      return;
    }
    double x = 0.0;
    if (v->is_floating()) {
      x = v->as_floating();
    } else if (v->is_integer()) {
      x = static_cast<double>(v->as_integer());
    } else {
      fail(*v, key, "expects a number" + (unit.empty() ? std::string() : " (unit: " + unit + ")") +
                        ", got a " + typeName(*v));
    }
    const bool below = openLo ? !(x > lo) : !(x >= lo);
    const bool above = openHi ? !(x < hi) : !(x <= hi);
    if (!std::isfinite(x) || below || above) {
      std::ostringstream os;
      os << "value " << x << " is out of range " << (openLo ? "(" : "[") << lo << ", " << hi << (openHi ? ")" : "]");
      if (!unit.empty()) os << " (unit: " << unit << ")";
      fail(*v, key, os.str());
    }
    out = x;
    resolve(key, resolvedNumber(out));
  }
  // The resolved value of every key read, given or default (Scene::canonical).
  void resolve(const std::string& key, const std::string& value) const {
    if (gResolved) gResolved->push_back(section_ + "." + key + " = " + value);
  }

  void real(const std::string& key, std::optional<double>& out, double lo, double hi, const std::string& unit,
            bool openLo = false, bool openHi = false) {
    double x = 0.0;
    const bool present = find(key) != nullptr;
    optional_ = true;  // an absent optional has no value to resolve
    real(key, x, lo, hi, unit, openLo, openHi);
    optional_ = false;
    if (present) out = x;
  }

  void integer(const std::string& key, std::int64_t& out, std::int64_t lo, std::int64_t hi) {
    known_.push_back(key);
    const Value* v = find(key);
    if (!v) {
      resolve(key, std::to_string(out));
      return;
    }
    if (!v->is_integer()) fail(*v, key, "expects an integer, got a " + typeName(*v));
    const std::int64_t x = v->as_integer();
    if (x < lo || x > hi) fail(*v, key, "value " + std::to_string(x) + " is out of range [" + std::to_string(lo) + ", " +
                                            std::to_string(hi) + "]");
    out = x;
    resolve(key, std::to_string(out));
  }

  void boolean(const std::string& key, bool& out) {
    known_.push_back(key);
    const Value* v = find(key);
    if (v) {
      if (!v->is_boolean()) fail(*v, key, "expects true or false, got a " + typeName(*v));
      out = v->as_boolean();
    }
    resolve(key, out ? "true" : "false");
  }

  void choice(const std::string& key, std::string& out, const std::vector<std::string>& allowed) {
    known_.push_back(key);
    const Value* v = find(key);
    if (!v) {
      resolve(key, "\"" + out + "\"");
      return;
    }
    if (!v->is_string()) fail(*v, key, "expects a string, got a " + typeName(*v));
    const std::string s = v->as_string();
    if (std::find(allowed.begin(), allowed.end(), s) == allowed.end())
      fail(*v, key, "'" + s + "' is not one of: " + joined(allowed) + suggestion(s, allowed));
    out = s;
    resolve(key, "\"" + out + "\"");
  }

  template <std::size_t N>
  void vector(const std::string& key, std::array<double, N>& out, const std::string& unit) {
    known_.push_back(key);
    const Value* v = find(key);
    const auto resolveAll = [&] {
      std::string all = "[";
      for (std::size_t i = 0; i < N; ++i) all += (i ? ", " : "") + resolvedNumber(out[i]);
      resolve(key, all + "]");
    };
    if (!v) {
      resolveAll();
      return;
    }
    if (!v->is_array() || v->as_array().size() != N)
      fail(*v, key, "expects an array of " + std::to_string(N) + " numbers (unit: " + unit + ")");
    for (std::size_t i = 0; i < N; ++i) {
      const Value& e = v->as_array()[i];
      if (e.is_floating()) {
        out[i] = e.as_floating();
      } else if (e.is_integer()) {
        out[i] = static_cast<double>(e.as_integer());
      } else {
        fail(*v, key, "expects an array of " + std::to_string(N) + " numbers (unit: " + unit + ")");
      }
      if (!std::isfinite(out[i])) fail(*v, key, "has a non-finite entry");
    }
    resolveAll();
  }

  void names(const std::string& key, std::vector<std::string>& out, const std::vector<std::string>& allowed) {
    known_.push_back(key);
    const Value* v = find(key);
    const auto resolveAll = [&] {
      std::string all = "[";
      for (std::size_t i = 0; i < out.size(); ++i) all += (i ? ", " : "") + ("\"" + out[i] + "\"");
      resolve(key, all + "]");
    };
    if (!v) {
      resolveAll();
      return;
    }
    if (!v->is_array()) fail(*v, key, "expects an array of names");
    out.clear();
    for (const Value& e : v->as_array()) {
      if (!e.is_string()) fail(e, key, "expects an array of names");
      const std::string name = e.as_string();
      if (std::find(allowed.begin(), allowed.end(), name) == allowed.end())
        fail(e, key, "'" + name + "' is not one of: " + joined(allowed) + suggestion(name, allowed));
      out.push_back(name);
    }
    resolveAll();
  }

  /// The value of `key`, if given, for a key read by hand (it is then a known key).
  const Value* take(const std::string& key) {
    known_.push_back(key);
    return find(key);
  }

  /// A key this section does not read as written, but would with another choice (a constant
  /// of another model): given, it is an error saying so rather than "unknown".
  void readElsewhere(const std::string& key, const std::string& note) { elsewhere_.emplace(key, note); }

  [[noreturn]] void fail(const Value& v, const std::string& key, const std::string& what) const {
    throw SceneError(where(v) + ": [" + section_ + "] " + key + ": " + what);
  }

 private:
  const Value* find(const std::string& key) const {
    const auto& t = table_.as_table();
    const auto it = t.find(key);
    return it == t.end() ? nullptr : &it->second;
  }
  static std::string typeName(const Value& v) {
    std::ostringstream os;
    os << v.type();
    return os.str();
  }

  const Value& table_;
  std::string section_;
  std::vector<std::string> known_;
  std::map<std::string, std::string> elsewhere_;
  bool optional_ = false;
};

// The constants the chosen model of `kind` reads (contact/models.hpp: key, unit, range, the
// settings field), after `selector` (the section's key naming the model). A constant only
// another model of the kind reads is an error naming that model.
void readModelConstants(SectionReader& r, contact::ModelKind kind, const std::string& selector,
                        contact::ContactLawSettings& law, const std::string& chosen) {
  const contact::ContactModel* model = contact::findContactModel(kind, chosen);
  for (const contact::ModelConstant& c : model->constants)
    r.real(c.key, law.*c.field, c.lower, c.upper, c.unit, c.openLower, c.openUpper);
  for (const contact::ContactModel& other : contact::contactModels()) {
    if (other.kind != kind || &other == model) continue;
    for (const contact::ModelConstant& c : other.constants)
      r.readElsewhere(c.key, std::string("a constant of ") + selector + " = \"" + other.name + "\" (" + c.meaning +
                                 "), not of \"" + chosen + "\"");
  }
}

const std::vector<std::string> kSections = {"grain", "fill",  "container",   "gravity", "contact", "friction",
                                            "tapping", "relax", "integration", "run",     "grains",  "output"};

void applyOverride(Value& data, const std::string& assignment) {
  const std::string origin = "--set " + assignment;
  const auto equals = assignment.find('=');
  const auto dot = assignment.find('.');
  if (equals == std::string::npos) throw SceneError(origin + ": expected section.key=value or section={...}");
  auto trim = [](std::string& s) {
    s.erase(0, s.find_first_not_of(" \t"));
    s.erase(s.find_last_not_of(" \t") + 1);
  };
  if (dot == std::string::npos || dot > equals) {
    // section={key = value, ...}: the whole section replaced (so that a key the file gives can be
    // left out, e.g. another tangential model's constant), checked like the file.
    std::string section = assignment.substr(0, equals);
    trim(section);
    if (std::find(kSections.begin(), kSections.end(), section) == kSections.end())
      throw SceneError(origin + ": expected section.key=value or section={...}; unknown section [" + section + "]" +
                       suggestion(section, kSections) + "; known sections: " + joined(kSections));
    std::istringstream snippet("replaced = " + assignment.substr(equals + 1) + "\n");
    Value parsed;
    try {
      parsed = toml::parse<toml::discard_comments, std::map, std::vector>(snippet, origin);
    } catch (const toml::syntax_error& e) {
      throw SceneError(origin + ": not a TOML inline table: " + firstLine(e.what()));
    }
    const Value& table = parsed.as_table().at("replaced");
    if (!table.is_table() || section == "grains")
      throw SceneError(origin + ": [" + section + "] can only be replaced by an inline table, {key = value, ...}");
    data.as_table()[section] = table;
    return;
  }
  std::string section = assignment.substr(0, dot);
  std::string key = assignment.substr(dot + 1, equals - dot - 1);
  trim(section);
  trim(key);
  std::istringstream snippet(key + " = " + assignment.substr(equals + 1) + "\n");
  Value parsed;
  try {
    parsed = toml::parse<toml::discard_comments, std::map, std::vector>(snippet, origin);
  } catch (const toml::syntax_error& e) {
    // A bare word is the usual slip: a TOML string needs its quotes (and the shell eats them).
    const std::string value = assignment.substr(equals + 1);
    const bool word = !value.empty() && value.find_first_not_of(
        "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.") == std::string::npos &&
        std::isalpha(static_cast<unsigned char>(value.front()));
    throw SceneError(origin + ": not a TOML value: " + firstLine(e.what()) +
                     (word ? "; a string needs quotes: --set '" + section + "." + key + "=\"" + value + "\"'" : std::string()));
  }
  if (std::find(kSections.begin(), kSections.end(), section) == kSections.end()) {
    throw SceneError(origin + ": unknown section [" + section + "]" + suggestion(section, kSections) +
                     "; known sections: " + joined(kSections));
  }
  if (!data.contains(section)) data.as_table()[section] = Value(toml::table{});
  Value& target = data.as_table()[section];
  if (!target.is_table()) throw SceneError(origin + ": [" + section + "] is not a table in the scene");
  target.as_table()[key] = parsed.as_table().at(key);
}

// [grain] spheres: a CSV file (its name relative to the scene file's folder, or to the current
// one from --set) or an inline array of [x, y, z, radius]; spheres_unit goes with the inline
// form only (a file states its own). A file is replaced in `grain` by its spheres inline, so
// that the scene recorded in the run holds them (returns true then).
bool readSpheres(SectionReader& r, Value& grain, GrainSection& out, const std::string& sceneName, bool fromOverride) {
  const Value* spheres = r.take("spheres");
  const Value* unit = r.take("spheres_unit");
  if (!spheres) {
    if (unit) r.fail(*unit, "spheres_unit", "goes with spheres (an inline array of [x, y, z, radius])");
    return false;
  }
  bool replaced = false;
  if (spheres->is_string()) {
    if (unit) r.fail(*unit, "spheres_unit", "a spheres file states its own unit in its first line");
    std::filesystem::path file = spheres->as_string().str;
    if (file.is_relative() && !fromOverride) file = std::filesystem::path(sceneName).parent_path() / file;
    SpheresFile read;
    try {
      read = readSpheresFile(file.string());
    } catch (const SceneError& e) {
      r.fail(*spheres, "spheres", e.what());
    }
    out.spheres = read.spheres;
    out.spheresUnit = read.unit;
    toml::array rows;
    for (const auto& s : out.spheres) rows.push_back(Value(toml::array{s[0], s[1], s[2], s[3]}));
    grain.as_table()["spheres"] = Value(rows);
    grain.as_table()["spheres_unit"] = Value(out.spheresUnit);
    replaced = true;
  } else if (spheres->is_array()) {
    const std::string rowShape = "expects a file name or an array of [x, y, z, radius] rows";
    for (const Value& row : spheres->as_array()) {
      if (!row.is_array() || row.as_array().size() != 4) r.fail(*spheres, "spheres", rowShape);
      std::array<double, 4> sphere{};
      for (std::size_t k = 0; k < 4; ++k) {
        const Value& e = row.as_array()[k];
        if (e.is_floating()) sphere[k] = e.as_floating();
        else if (e.is_integer()) sphere[k] = static_cast<double>(e.as_integer());
        else r.fail(*spheres, "spheres", rowShape);
        if (!std::isfinite(sphere[k])) r.fail(*spheres, "spheres", "has a non-finite entry");
      }
      if (!(sphere[3] > 0.0)) r.fail(*spheres, "spheres", "a radius must be positive");
      out.spheres.push_back(sphere);
    }
    if (out.spheres.empty()) r.fail(*spheres, "spheres", "holds no sphere");
    if (!unit) r.fail(*spheres, "spheres", "inline spheres need spheres_unit = \"m\" or \"diameters\"");
    if (!unit->is_string() || std::find(sphereUnits().begin(), sphereUnits().end(), unit->as_string()) == sphereUnits().end())
      r.fail(*unit, "spheres_unit", "expects \"m\" or \"diameters\"");
    out.spheresUnit = unit->as_string();
  } else {
    r.fail(*spheres, "spheres", "expects a file name or an array of [x, y, z, radius] rows");
  }
  std::string resolved = "[";
  for (std::size_t i = 0; i < out.spheres.size(); ++i) {
    resolved += i ? ", [" : "[";
    for (std::size_t k = 0; k < 4; ++k) resolved += (k ? ", " : "") + resolvedNumber(out.spheres[i][k]);
    resolved += "]";
  }
  r.resolve("spheres", resolved + "]");
  r.resolve("spheres_unit", "\"" + out.spheresUnit + "\"");
  return replaced;
}

Scene readScene(Value data, const std::string& name, const std::string& originalText, bool overridden,
                const std::vector<std::string>& overrides) {
  Scene s;
  s.fileName = name;
  std::vector<std::string> resolved;
  struct Sink {  // gResolved points at `resolved` while this scene is read, whatever is thrown
    explicit Sink(std::vector<std::string>* to) { gResolved = to; }
    ~Sink() { gResolved = nullptr; }
  } sink(&resolved);
  for (const auto& [section, value] : data.as_table()) {
    if (std::find(kSections.begin(), kSections.end(), section) == kSections.end()) {
      throw SceneError(where(value) + ": unknown section [" + section + "]" + suggestion(section, kSections) +
                       "; known sections: " + joined(kSections));
    }
    if (section == "grains") {
      if (!value.is_array()) throw SceneError(where(value) + ": 'grains' must be an array of tables ([[grains]])");
      continue;
    }
    if (!value.is_table()) throw SceneError(where(value) + ": '" + section + "' must be a section ([" + section + "])");
  }
  auto section = [&](const std::string& key) -> const Value* {
    return data.contains(key) ? &data.at(key) : nullptr;
  };
  // A section whose absence means its defaults, not an effect left out: read as empty, so that
  // its defaults are resolved as if it were given (Scene::canonical).
  static const Value kEmpty = Value(toml::table{});
  auto defaulted = [&](const std::string& key) -> const Value* {
    const Value* t = section(key);
    return t ? t : &kEmpty;
  };
  const double inf = std::numeric_limits<double>::infinity();

  if (const Value* t = defaulted("grain")) {
    SectionReader r(*t, "grain");
    r.real("sphericity", s.grain.sphericity, 0.0, 1.0, "", true, false);
    r.real("arm_ratio", s.grain.armRatio, 0.0, 1.5, "", false, true);
    const bool spheresFromOverride = std::any_of(overrides.begin(), overrides.end(), [](const std::string& o) {
      std::string key = o.substr(0, o.find('='));
      key.erase(std::remove(key.begin(), key.end(), ' '), key.end());
      return key == "grain.spheres";
    });
    Value grainCopy = *t;
    if (readSpheres(r, grainCopy, s.grain, name, spheresFromOverride)) {
      data.as_table()["grain"] = grainCopy;
      overridden = true;  // the recorded text holds the file's spheres
    }
    r.real("diameter", s.grain.diameter, 0.0, inf, "m", true, true);
    r.real("density", s.grain.density, 0.0, inf, "kg/m^3", true, true);
    if (s.grain.sphericity && s.grain.armRatio)
      r.fail(t->at("arm_ratio"), "arm_ratio", "give sphericity or arm_ratio, not both");
    if (!s.grain.spheres.empty() && (s.grain.sphericity || s.grain.armRatio)) {
      const std::string key = s.grain.sphericity ? "sphericity" : "arm_ratio";
      r.fail(t->at(key), key, "give the paper's family (sphericity or arm_ratio) or spheres, not both");
    }
    if (s.grain.spheresUnit == "m" && t->contains("diameter"))
      r.fail(t->at("diameter"), "diameter", "spheres in metres fix the grain's size; diameter goes with spheres in \"diameters\"");
  }
  if (!s.grain.sphericity && !s.grain.armRatio && s.grain.spheres.empty()) s.grain.sphericity = 0.798;
  if (const Value* t = section("fill")) {
    FillSection f;
    SectionReader r(*t, "fill");
    r.integer("count", f.count, 1, 1000000);
    r.real("clearance", f.clearance, 0.0, 10.0, "bounding diameters");
    r.real("batch_height", f.batchHeight, 0.0, 100.0, "m");
    s.fill = f;
  }
  if (const Value* t = section("container")) {
    ContainerSection c;
    SectionReader r(*t, "container");
    r.real("radius", c.radius, 0.0, inf, "m", true, true);
    r.real("floor_z", c.floorZ, -inf, inf, "m", true, true);
    r.real("lid_z", c.lidZ, -inf, inf, "m", true, true);
    if (c.lidZ && *c.lidZ <= c.floorZ) r.fail(t->at("lid_z"), "lid_z", "the lid must be above the floor");
    s.container = c;
  }
  if (const Value* t = section("gravity")) {
    GravitySection g;
    SectionReader r(*t, "gravity");
    r.real("acceleration", g.acceleration, 0.0, inf, "m/s^2", false, true);
    s.gravity = g;
  }
  if (const Value* t = defaulted("contact")) {
    SectionReader r(*t, "contact");
    r.choice("normal", s.contact.normalModel, contact::contactModelNames(contact::ModelKind::Normal));
    readModelConstants(r, contact::ModelKind::Normal, "normal", s.contact, s.contact.normalModel);
    r.choice("damping", s.contact.dampingModel, contact::contactModelNames(contact::ModelKind::Damping));
    readModelConstants(r, contact::ModelKind::Damping, "damping", s.contact, s.contact.dampingModel);
    // Without a dashpot every contact is elastic: ε = 1 in the contact time (models.cpp).
    if (!contact::findContactModel(contact::ModelKind::Damping, s.contact.dampingModel)->historySize)
      s.contact.restitution = 1.0;
    r.boolean("clamp_attractive", s.contact.clampAttractiveNormalForce);
    r.boolean("damping_for_step", s.contact.dampingForStep);
    r.boolean("implicit_dashpots", s.contact.implicitDashpots);
  }
  if (const Value* t = section("friction")) {
    FrictionSection f;
    SectionReader r(*t, "friction");
    r.choice("model", f.model, contact::contactModelNames(contact::ModelKind::Tangential));
    readModelConstants(r, contact::ModelKind::Tangential, "model", s.contact, f.model);
    r.boolean("walls", s.contact.frictionalWalls);
    s.friction = f;
    s.contact.tangentialModel = f.model;
  }
  s.contact.tangential = s.friction.has_value();
  if (const Value* t = section("tapping")) {
    TappingSection tap;
    SectionReader r(*t, "tapping");
    r.integer("taps", tap.taps, 0, 100000000);
    r.real("gamma", tap.gamma, 0.0, inf, "", true, true);
    r.real("frequency", tap.frequency, 0.0, inf, "Hz", true, true);
    s.tapping = tap;
  }
  if (const Value* t = defaulted("relax")) {
    SectionReader r(*t, "relax");
    r.real("kinetic_energy", s.relax.kineticEnergy, 0.0, inf, "J", true, true);
    r.real("max_speed", s.relax.maxSpeed, 0.0, inf, "m/s", true, true);
    r.real("min_duration", s.relax.minDuration, 0.0, inf, "s", false, true);
    r.real("max_time", s.relax.maxTime, 0.0, inf, "s", true, true);
    // A grain released at rest in free fall is slower than max_speed for max_speed / g: a
    // shorter min_duration would call a column (or a poured slab) that has not yet fallen at rest.
    const double g = s.gravity ? s.gravity->acceleration : 0.0;
    if (g > 0.0 && s.relax.minDuration * g <= s.relax.maxSpeed) {
      const std::string key = t->contains("min_duration") ? "min_duration" : "max_speed";
      std::ostringstream os;
      os << "min_duration = " << s.relax.minDuration << " s must exceed max_speed / g = " << s.relax.maxSpeed / g
         << " s, or grains released at rest in free fall would count as at rest";
      r.fail(t->at(key), key, os.str());
    }
  }
  if (const Value* t = defaulted("integration")) {
    SectionReader r(*t, "integration");
    // Below n = 2 the step exceeds the stability limit of the explicit scheme (ω dt > 2 for
    // the stiffest contact): refused here rather than run into NaNs.
    r.real("dt_fraction", s.integration.dtFraction, 2.0, 1e6, "", true, false);
    r.integer("threads", s.integration.threads, 1, 256);
    r.boolean("adaptive_threads", s.integration.adaptiveThreads);
    r.real("verlet_skin", s.integration.verletSkin, 0.0, 10.0, "smallest child radii", true, false);
    r.real("max_overlap", s.integration.maxOverlap, 0.0, 2.0, "smallest child radii", true, false);
  }
  if (const Value* t = defaulted("run")) {
    SectionReader r(*t, "run");
    r.choice("engine", s.run.engine, {"dem", "bullet"});
    std::int64_t seed = 1;
    r.integer("seed", seed, 0, std::numeric_limits<std::int64_t>::max());
    s.run.seed = static_cast<std::uint64_t>(seed);
    r.real("duration", s.run.duration, 0.0, inf, "s", true, true);
    r.real("dt", s.run.dt, 0.0, inf, "s", true, true);
  }
  if (const Value* list = section("grains")) {
    for (const Value& entry : list->as_array()) {
      if (!entry.is_table()) throw SceneError(where(entry) + ": each [[grains]] entry must be a table");
      ExplicitGrain g;
      SectionReader r(entry, "grains");
      r.vector("position", g.position, "m");
      r.vector("orientation", g.orientation, "quaternion w, x, y, z");
      r.vector("velocity", g.velocity, "m/s");
      r.vector("angular_velocity", g.angularVelocity, "rad/s");
      const double norm = std::sqrt(g.orientation[0] * g.orientation[0] + g.orientation[1] * g.orientation[1] +
                                    g.orientation[2] * g.orientation[2] + g.orientation[3] * g.orientation[3]);
      if (!(norm > 0.0)) r.fail(entry.at("orientation"), "orientation", "the quaternion must not be zero");
      for (double& q : g.orientation) q /= norm;
      s.grains.push_back(g);
    }
    if (s.fill) throw SceneError(where(*list) + ": give [fill] or [[grains]], not both");
  }
  if (const Value* t = defaulted("output")) {
    SectionReader r(*t, "output");
    r.integer("snapshot_every", s.output.snapshotEvery, 0, 100000000);
    r.boolean("child_spheres", s.output.childSpheres);
    r.integer("trajectory_every", s.output.trajectoryEvery, 0, 100000000);
    r.names("observables", s.output.observables, knownObservables());
  }
  if (!s.fill && s.grains.empty()) {
    throw SceneError(name + ": the scene has no grains: give a [fill] section or [[grains]] entries");
  }
  if (s.tapping && !s.container) {
    throw SceneError(name + ": [tapping] drives the container, but the scene has no [container]");
  }
  if (!s.fill && !s.run.duration) {
    throw SceneError(name + ": the scene needs a [fill] section (the tapping protocol) or [run] duration");
  }
  s.text = overridden ? toml::format(data) : originalText;
  for (const std::string& line : resolved) s.canonical += line + "\n";
  return s;
}

}  // namespace

const std::vector<std::string>& knownObservables() {
  static const std::vector<std::string> names = analysis::observableNames();
  return names;
}

bool Scene::observes(const std::string& name) const {
  return std::find(output.observables.begin(), output.observables.end(), name) != output.observables.end();
}

std::vector<std::string> Scene::effects() const {
  std::vector<std::string> e;
  if (container) e.push_back(container->lidZ ? "container(cylinder, floor, lid)" : "container(cylinder, floor)");
  if (gravity) e.push_back("gravity");
  if (friction) e.push_back("friction");
  if (tapping) e.push_back("tapping");
  if (fill) e.push_back("fill");
  if (output.trajectoryEvery > 0) e.push_back("trajectory");
  return e;
}

Scene parseScene(const std::string& text, const std::string& name, const std::vector<std::string>& overrides) {
  Value data;
  std::istringstream in(text);
  try {
    data = toml::parse<toml::discard_comments, std::map, std::vector>(in, name);
  } catch (const toml::syntax_error& e) {
    throw SceneError(name + ":" + std::to_string(e.location().line()) + ": TOML syntax error: " + firstLine(e.what()));
  }
  for (const std::string& o : overrides) applyOverride(data, o);
  try {
    Scene s = readScene(data, name, text, !overrides.empty(), overrides);
    s.overrides = overrides;
    return s;
  } catch (const toml::exception& e) {
    throw SceneError(name + ": " + firstLine(e.what()));
  }
}

std::string Scene::origin(const std::string& sectionKey) const {
  for (auto o = overrides.rbegin(); o != overrides.rend(); ++o) {
    std::string key = o->substr(0, o->find('='));
    key.erase(std::remove(key.begin(), key.end(), ' '), key.end());
    // The key itself, or its whole section replaced (--set section={...}).
    if (key == sectionKey || key == sectionKey.substr(0, sectionKey.find('.'))) return "--set " + *o;
  }
  return fileName;
}

Scene loadScene(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path);
  if (!in) throw SceneError(path + ": cannot open the scene file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return parseScene(buffer.str(), path, overrides);
}

}  // namespace interlock::scene
