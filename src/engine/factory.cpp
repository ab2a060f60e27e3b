#include <stdexcept>

#include "engine/bullet/bullet_engine.hpp"
#include "engine/dem/dem_engine.hpp"
#include "engine/engine.hpp"

namespace interlock::engine {

std::vector<std::string> engineNames() { return {"dem", "bullet"}; }

std::unique_ptr<Engine> makeEngine(const std::string& name, const WorldSpec& spec) {
  if (name == "dem") return std::make_unique<DemEngine>(spec);
  if (name == "bullet") return std::make_unique<bullet::BulletEngine>(spec);
  std::string known;
  for (const std::string& n : engineNames()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown engine '" + name + "' (known: " + known + ")");
}

}  // namespace interlock::engine
