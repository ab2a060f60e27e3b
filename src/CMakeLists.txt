# One library per layer; each lists its sources explicitly.

add_library(interlock_geometry
  geometry/sphere_union.cpp
  geometry/grain.cpp)
target_include_directories(interlock_geometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(interlock_geometry PUBLIC Eigen3::Eigen PRIVATE interlock_flags)

add_library(interlock_contact
  contact/contact_law.cpp
  contact/models.cpp)
target_include_directories(interlock_contact PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(interlock_contact PUBLIC Eigen3::Eigen PRIVATE interlock_flags)

# The plain types every layer shares (grain state, container, contact record): header only.
add_library(interlock_types INTERFACE)
target_include_directories(interlock_types INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(interlock_types INTERFACE Eigen3::Eigen)

# The engine interface and what every engine shares (time-step estimate).
add_library(interlock_engine_core
  engine/engine_common.cpp
  engine/thread_choice.cpp
  engine/step_team.cpp)
target_link_libraries(interlock_engine_core PUBLIC interlock_types interlock_geometry interlock_contact PRIVATE OpenMP::OpenMP_CXX interlock_flags)

add_library(interlock_engine_dem
  engine/dem/dem_engine.cpp)
target_link_libraries(interlock_engine_dem PUBLIC interlock_engine_core PRIVATE OpenMP::OpenMP_CXX interlock_flags)

add_library(interlock_engine_bullet
  engine/bullet/container_shape.cpp
  engine/bullet/clump_algorithms.cpp
  engine/bullet/bullet_engine.cpp)
target_link_libraries(interlock_engine_bullet PUBLIC interlock_engine_core PkgConfig::BULLET PRIVATE OpenMP::OpenMP_CXX interlock_flags)

# The factory: the one place that knows every engine.
add_library(interlock_engines
  engine/factory.cpp)
target_link_libraries(interlock_engines PUBLIC interlock_engine_core
  PRIVATE interlock_engine_dem interlock_engine_bullet interlock_flags)

add_library(interlock_protocol
  protocol/placement.cpp
  protocol/world_builder.cpp
  protocol/protocol.cpp
  protocol/pour.cpp
  protocol/run_plan.cpp)
target_link_libraries(interlock_protocol PUBLIC interlock_engine_core interlock_scene PRIVATE interlock_analysis interlock_flags)

add_library(interlock_analysis
  analysis/coordination.cpp
  analysis/observables.cpp
  analysis/registry.cpp)
target_link_libraries(interlock_analysis PUBLIC interlock_engine_core PRIVATE interlock_flags)

add_library(interlock_scene
  scene/scene.cpp
  scene/spheres_file.cpp)
target_link_libraries(interlock_scene PUBLIC interlock_contact PRIVATE interlock_analysis toml11::toml11 interlock_flags)

add_library(interlock_io
  io/run_file.cpp)
target_include_directories(interlock_io PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(interlock_io PUBLIC interlock_types PRIVATE interlock_analysis ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES} interlock_flags)

# Every command's logic (run, analyze, compare, bench, plan, shape, measure); app/ only parses the
# command line and calls it.
add_library(interlock_commands
  commands/exit_codes.cpp
  commands/plan.cpp
  commands/measure.cpp
  commands/rest_state.cpp
  commands/run.cpp
  commands/run_checks.cpp
  commands/output_guard.cpp
  commands/analyze.cpp
  commands/bench.cpp
  commands/compare.cpp
  commands/shape.cpp
  commands/export_lammps.cpp)
target_link_libraries(interlock_commands PUBLIC interlock_scene
  PRIVATE interlock_engines interlock_protocol interlock_analysis interlock_io interlock_flags toml11::toml11)
