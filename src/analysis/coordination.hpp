#pragma once
#include <array>
// Z (neighbours touched) and C (contacts) per grain, paper Sec. III: "Z corresponds to the
// number of neighbors with which at least one contact exists"; C counts every contact, so
// two grains touching at k child pairs add 1 to Z and k to C of each.

#include <vector>

#include "engine/engine.hpp"

namespace interlock::analysis {

struct Coordination {
  double meanZ = 0.0;            ///< mean over all grains, rattlers included
  double meanC = 0.0;
  double rattlerFraction = 0.0;  ///< grains with no grain-grain contact
  double meanWallContacts = 0.0; ///< child-wall contacts per grain, reported separately
  long contactCount = 0;         ///< grain-grain child contacts in the packing
  long neighbourPairs = 0;       ///< grain pairs with at least one contact
  std::vector<int> contacts;     ///< C of each grain (its grain-grain contacts)
  std::vector<int> neighbours;   ///< Z of each grain
};

/// From contact records (any engine): grain-grain records (grainB >= 0) count for Z and C.
Coordination coordination(std::size_t grainCount, const std::vector<engine::ContactRecord>& contacts);

/// Independent recount from positions and orientations: every child pair of every grain pair
/// (O(N² K²), for tests and verification) with the engines' kernel (contact::sphereSphere) but
/// none of their neighbour search: contact when the centres are closer than r_a + r_b.
std::vector<engine::ContactRecord> bruteForceContacts(const geometry::GrainShape& shape,
                                                      const std::vector<engine::GrainState>& grains);

/// Where the grains' child spheres are: every child's world centre (grain-major, in the shape's
/// child order) and each grain's body axes in the world frame (the columns of its rotation).
struct ChildView {
  std::vector<engine::Vec3> positions;
  std::array<std::vector<engine::Vec3>, 3> axes;
};
ChildView childView(const geometry::GrainShape& shape, const std::vector<engine::GrainState>& grains);

/// All contacts of the engine's current positions (it refreshes them first: Engine::refreshContacts).
std::vector<engine::ContactRecord> contactsOf(engine::Engine& engine);

}  // namespace interlock::analysis
