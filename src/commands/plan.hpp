#pragma once
// `interlock plan SCENE`: what a run of the scene would do, resolved but not run: the grain,
// the time step and the contact times it derives from, the laws, the protocol, the effects.
// Scripts read these constants from `plan --json` instead of deriving them again.

#include <iosfwd>

#include "commands/run.hpp"

namespace interlock::commands {

/// Uses the scene, --set, --engine, --taps and --seed of `options`. Exit codes as runScene.
/// `placement` (JSON only) adds what another code needs to start the same run
/// (validation/peers/yade_run.py): the grain's child spheres and exact inertia, the container,
/// the tap's frequency and the fill's initial placement, to 17 digits.
int printPlan(const RunOptions& options, bool json, bool placement, std::ostream& out, std::ostream& err);

}  // namespace interlock::commands
