# The model factory and path helpers shared by the tests and the benchmarks (either may be built
# without the other).
file(GLOB GAIT_TEST_SUPPORT CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(gait_test_support STATIC ${GAIT_TEST_SUPPORT})
target_include_directories(gait_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gait_test_support PUBLIC gait gait_ipopt gait_nlopt)
target_compile_definitions(gait_test_support PUBLIC
  GAIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GAIT_BINARY_DIR="${PROJECT_BINARY_DIR}")
