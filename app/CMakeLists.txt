add_executable(interlock main.cpp shape_command.cpp run_command.cpp analyze_command.cpp bench_command.cpp compare_command.cpp plan_command.cpp measure_command.cpp export_command.cpp)
target_link_libraries(interlock PRIVATE interlock_geometry interlock_commands CLI11::CLI11 interlock_flags)
target_compile_definitions(interlock PRIVATE INTERLOCK_VERSION="${PROJECT_VERSION}" INTERLOCK_GIT_HASH="${INTERLOCK_GIT_HASH}")
