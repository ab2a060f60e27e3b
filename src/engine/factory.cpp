#include <stdexcept>

#include "engine/dem/dem_engine.hpp"
#include "engine/engine.hpp"

namespace interlock::engine {

std::vector<std::string> engineNames() { return {"dem"}; }

std::unique_ptr<Engine> makeEngine(const std::string& name, const WorldSpec& spec) {
  if (name == "dem") return std::make_unique<DemEngine>(spec);
  throw std::invalid_argument("unknown engine '" + name + "' (known: dem)");
}

}  // namespace interlock::engine
