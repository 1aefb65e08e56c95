file(GLOB GAIT_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(gait_cli ${GAIT_CLI_SOURCES})
set_target_properties(gait_cli PROPERTIES OUTPUT_NAME gait RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(gait_cli PRIVATE gait gait_ipopt gait_nlopt CLI11::CLI11 nlohmann_json::nlohmann_json)
