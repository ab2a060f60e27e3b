cmake_minimum_required(VERSION 3.20)
project(interlock VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(INTERLOCK_WERROR "Treat warnings as errors (CI turns this on)" OFF)
option(INTERLOCK_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(PkgConfig REQUIRED)
# Debian ships float and double builds of Bullet side by side; find_package(Bullet)
# finds the float one, so take the double build through its pkg-config file (docs/bullet.md).
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet-float64)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(CLI11 REQUIRED)
find_package(toml11 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(GTest REQUIRED)

# Flags for our own targets only: warnings, and in the optimised builds -O3 without errno from
# the math functions (after CMake's -O2, so it wins). Both keep IEEE arithmetic as written: a
# run's bits are the same as at -O2, and a step of either engine is 3-6% cheaper
# (docs/performance.md).
add_library(interlock_flags INTERFACE)
target_compile_options(interlock_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion-null
  $<$<CONFIG:Release,RelWithDebInfo>:-O3> $<$<CONFIG:Release,RelWithDebInfo>:-fno-math-errno>)
if(INTERLOCK_WERROR)
  target_compile_options(interlock_flags INTERFACE -Werror)
endif()
if(INTERLOCK_SANITIZE)
  target_compile_options(interlock_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(interlock_flags INTERFACE -fsanitize=address,undefined)
endif()

# The git hash is recorded in every output file.
execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE INTERLOCK_GIT_HASH
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT INTERLOCK_GIT_HASH)
  set(INTERLOCK_GIT_HASH "unknown")
endif()
# CMake configures again when HEAD moves (a commit, a checkout: git appends to logs/HEAD), so a
# build made after a commit records that commit, not the one the build directory was set up at.
execute_process(COMMAND git rev-parse --absolute-git-dir
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE INTERLOCK_GIT_DIR
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(INTERLOCK_GIT_DIR AND EXISTS "${INTERLOCK_GIT_DIR}/logs/HEAD")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${INTERLOCK_GIT_DIR}/logs/HEAD")
endif()

add_subdirectory(src)
add_subdirectory(app)

enable_testing()
add_subdirectory(tests)
