#include "commands/exit_codes.hpp"

#include <stdexcept>

#include "protocol/protocol.hpp"
#include "scene/scene.hpp"

namespace interlock::commands {

int exitCodeFor(const std::exception& error) {
  if (dynamic_cast<const scene::SceneError*>(&error) || dynamic_cast<const std::invalid_argument*>(&error))
    return kExitBadInput;
  if (dynamic_cast<const protocol::InstabilityError*>(&error)) return kExitUnstable;
  return kExitIo;
}

}  // namespace interlock::commands
