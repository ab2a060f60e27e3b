include(GoogleTest)

# Tier 1: closed-form unit tests of the pure kernels.
add_executable(test_geometry geometry_test.cpp)
target_link_libraries(test_geometry PRIVATE interlock_geometry GTest::gtest_main interlock_warnings)
gtest_discover_tests(test_geometry DISCOVERY_TIMEOUT 60)
