# One library per solver adapter; each implements gait::opt::Solver for the solver-agnostic NLP.
file(GLOB GAIT_IPOPT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ipopt/*.cpp)
add_library(gait_ipopt ${GAIT_IPOPT_SOURCES})
add_library(gait::ipopt ALIAS gait_ipopt)
target_include_directories(gait_ipopt PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gait_ipopt PUBLIC gait PRIVATE PkgConfig::IPOPT)

file(GLOB GAIT_NLOPT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/nlopt/*.cpp)
add_library(gait_nlopt ${GAIT_NLOPT_SOURCES})
add_library(gait::nlopt ALIAS gait_nlopt)
target_include_directories(gait_nlopt PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gait_nlopt PUBLIC gait PRIVATE NLopt::nlopt)
