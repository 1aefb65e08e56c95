cmake_minimum_required(VERSION 3.22)
project(gait VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Hybrid-zero-dynamics gait design for legged robots")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GAIT_BUILD_TESTS "Build the test suite" ON)
option(GAIT_BUILD_INTEGRATION_TESTS "Build the test executables labelled integration (tests/CMakeLists.txt)" ON)
option(GAIT_BUILD_BENCH "Build the benchmarks" ON)
option(BUILD_SHARED_LIBS "Build shared libraries" ON)
option(GAIT_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

# ccache, when present, lets several build directories of one tree share compiled objects.
find_program(GAIT_CCACHE ccache)
if(GAIT_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${GAIT_CCACHE})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GaitDependencies)   # every find_package, with the Debian package named on failure
include(GNUInstallDirs)

if(GAIT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wall> $<$<COMPILE_LANGUAGE:CXX>:-Wextra>)

# libgait: the dynamics engine, robot files, hybrid model, control, simulation, analysis, IO.
file(GLOB_RECURSE GAIT_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/libgait/src/*.cpp)
add_library(gait ${GAIT_LIB_SOURCES})
add_library(gait::gait ALIAS gait)
target_include_directories(gait PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/libgait/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gait
  PUBLIC Eigen3::Eigen
  PRIVATE tomlplusplus::tomlplusplus SUNDIALS::cvodes SUNDIALS::nvecserial
          SUNDIALS::sunmatrixdense SUNDIALS::sunlinsoldense
          hdf5::hdf5_cpp hdf5::hdf5 PkgConfig::CAIRO nlohmann_json::nlohmann_json)
configure_file(cmake/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/gait/version.hpp @ONLY)

# Solver adapters are separate libraries so that the NLP description stays solver-agnostic.
add_subdirectory(solvers)
add_subdirectory(cli)

if(GAIT_BUILD_TESTS OR GAIT_BUILD_BENCH)
  add_subdirectory(tests/support)
endif()
if(GAIT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GAIT_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# Installation and the package config used by find_package(gait).
include(CMakePackageConfigHelpers)
install(TARGETS gait gait_ipopt gait_nlopt EXPORT gaitTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS gait_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY libgait/include/gait DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY solvers/include/gait DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/generated/gait/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gait)
install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/gait/data)
install(EXPORT gaitTargets NAMESPACE gait:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gait)
configure_package_config_file(cmake/gaitConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/gaitConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gait)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gaitConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gaitConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/gaitConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gait)
