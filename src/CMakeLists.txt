# One library per layer; each lists its sources explicitly.

add_library(interlock_geometry
  geometry/sphere_union.cpp
  geometry/grain.cpp)
target_include_directories(interlock_geometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(interlock_geometry PUBLIC Eigen3::Eigen PRIVATE interlock_warnings)
