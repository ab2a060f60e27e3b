include(GoogleTest)

# Tier 1: closed-form unit tests of the pure kernels.
add_executable(test_geometry geometry_test.cpp)
target_link_libraries(test_geometry PRIVATE interlock_geometry GTest::gtest_main interlock_flags)
gtest_discover_tests(test_geometry DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

add_executable(test_contact contact_test.cpp)
target_link_libraries(test_contact PRIVATE interlock_contact GTest::gtest_main interlock_flags)
gtest_discover_tests(test_contact DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

# Tier 2: engine-level physical checks, for every engine.
add_executable(test_engine_physics engine_physics_test.cpp)
target_link_libraries(test_engine_physics PRIVATE interlock_engines GTest::gtest_main interlock_flags)
gtest_discover_tests(test_engine_physics DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

add_executable(test_engine_packing engine_packing_test.cpp)
target_link_libraries(test_engine_packing PRIVATE interlock_engines interlock_engine_bullet interlock_analysis interlock_protocol
  GTest::gtest_main interlock_flags)
gtest_discover_tests(test_engine_packing DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

add_executable(test_scene scene_test.cpp)
target_link_libraries(test_scene PRIVATE interlock_protocol interlock_scene GTest::gtest_main interlock_flags)
target_compile_definitions(test_scene PRIVATE INTERLOCK_TEST_SCENES="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
gtest_discover_tests(test_scene DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

add_executable(test_effects effects_test.cpp)
target_link_libraries(test_effects PRIVATE interlock_engines interlock_protocol interlock_scene GTest::gtest_main interlock_flags)
gtest_discover_tests(test_effects DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

# Tier 3: whole runs.
add_executable(test_run run_test.cpp)
target_include_directories(test_run PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(test_run PRIVATE interlock_commands interlock_io interlock_analysis ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES}
  GTest::gtest_main interlock_flags)
target_compile_definitions(test_run PRIVATE INTERLOCK_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(test_run DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

add_executable(test_resume resume_test.cpp)
target_link_libraries(test_resume PRIVATE interlock_io GTest::gtest_main interlock_flags)
target_compile_definitions(test_resume PRIVATE INTERLOCK_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  INTERLOCK_BINARY="$<TARGET_FILE:interlock>")
add_dependencies(test_resume interlock)
gtest_discover_tests(test_resume DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

add_executable(test_analysis analysis_test.cpp)
target_link_libraries(test_analysis PRIVATE interlock_analysis GTest::gtest_main interlock_flags)
gtest_discover_tests(test_analysis DISCOVERY_TIMEOUT 60)

add_executable(test_cli cli_test.cpp)
target_link_libraries(test_cli PRIVATE GTest::gtest_main interlock_flags)
target_compile_definitions(test_cli PRIVATE INTERLOCK_SOURCE_DIR="${CMAKE_SOURCE_DIR}" INTERLOCK_BINARY="$<TARGET_FILE:interlock>")
add_dependencies(test_cli interlock)
gtest_discover_tests(test_cli DISCOVERY_TIMEOUT 60)

add_executable(test_hard_cases hard_cases_test.cpp)
target_link_libraries(test_hard_cases PRIVATE interlock_engines interlock_protocol interlock_scene GTest::gtest_main interlock_flags)
gtest_discover_tests(test_hard_cases DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

# The linearised-step analysis of validation/step_stability.py against the one-degree-of-freedom
# limits it must reproduce (omega dt < 2 undamped, c dt < 1 viscous; docs/physics.md).
add_test(NAME StepStability.SelfTestReproducesTheOneDegreeOfFreedomLimits
  COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/validation/step_stability.py --self-test)

# The three-code report's judging (validation/three_codes.py): one seed is not judged, two give
# |diff| / hypot(se_a, se_b), beyond 3 is flagged and judged again with the scatter pooled over
# the codes, each pile lands in its own code's row of its rest state; on made-up summaries with
# hand-worked answers.
add_test(NAME ThreeCodes.SelfTestJudgesOnlyWhatHasStandardErrors
  COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/validation/three_codes.py --self-test)

# Data safety through the binary: a full disk (a tmpfs, root only; skipped otherwise), a second
# writer, a damaged checkpoint.
add_executable(test_data_safety data_safety_test.cpp)
target_include_directories(test_data_safety PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(test_data_safety PRIVATE interlock_io ${HDF5_LIBRARIES} GTest::gtest_main interlock_flags)
target_compile_definitions(test_data_safety PRIVATE INTERLOCK_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  INTERLOCK_BINARY="$<TARGET_FILE:interlock>")
add_dependencies(test_data_safety interlock)
gtest_discover_tests(test_data_safety DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

# Working with runs: analyze --per-tap --csv, units on every dataset, run --from.
add_executable(test_working_with_runs working_with_runs_test.cpp)
target_include_directories(test_working_with_runs PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(test_working_with_runs PRIVATE interlock_commands interlock_io ${HDF5_LIBRARIES} GTest::gtest_main
  interlock_flags)
target_compile_definitions(test_working_with_runs PRIVATE INTERLOCK_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(test_working_with_runs DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

# The XDMF view read back by a real reader (meshio, Debian python3-meshio).
add_test(NAME Xdmf.ReadBackByMeshio
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/xdmf_read_test.py $<TARGET_FILE:interlock>
          ${CMAKE_CURRENT_SOURCE_DIR}/scenes/kill-resume.toml)

# The golden regression test: eta, Z, C per rest state of a small run, per engine (tests/golden/).
add_executable(test_golden golden_test.cpp)
target_link_libraries(test_golden PRIVATE interlock_commands interlock_io GTest::gtest_main interlock_flags)
target_compile_definitions(test_golden PRIVATE INTERLOCK_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(test_golden DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OMP_WAIT_POLICY=passive")

add_executable(test_export export_test.cpp)
target_include_directories(test_export PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(test_export PRIVATE interlock_commands interlock_io GTest::gtest_main interlock_flags)
target_compile_definitions(test_export PRIVATE INTERLOCK_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(test_export DISCOVERY_TIMEOUT 60)

# A 30-grain scene exported, run by LAMMPS on one rank and on two, read back by `interlock
# analyze` (validation/peers/lammps_run.py; skipped without Debian's lammps).
add_test(NAME LammpsRun.ThirtyGrainsOnOneAndTwoRanksReadBackAsRuns
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/lammps_run_test.py $<TARGET_FILE:interlock>)
set_tests_properties(LammpsRun.ThirtyGrainsOnOneAndTwoRanksReadBackAsRuns PROPERTIES SKIP_RETURN_CODE 77)

# YADE restarted from a state in motion as the DEM restarts it (validation/peers/yade_run.py
# --from --keep-velocities, the settling restart test's start; skipped without Debian's yade).
add_test(NAME YadeRun.AStateInMotionStartsInYadeAsInTheDem
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/yade_run_test.py $<TARGET_FILE:interlock>)
set_tests_properties(YadeRun.AStateInMotionStartsInYadeAsInTheDem PROPERTIES SKIP_RETURN_CODE 77)

# The pile's angular momentum about the cylinder's axis: conserved by both engines without a
# tangential force, changed by the walls with the paper's law, taken out by settling.despin
# (docs/lammps.md: why YADE's polygonal cylinder keeps its frictionless piles from rest).
add_test(NAME AxialSpin.ExactCylinderConservesItWithoutATangentialForce
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/axial_spin_test.py $<TARGET_FILE:interlock>)
