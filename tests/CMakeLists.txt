# Every tests/test_*.cpp is one GoogleTest executable; its tests are discovered by CTest.
# tests/support/ (gait_test_support, defined by the top level) holds the model factory and helpers
# shared by all tests and benchmarks.
include(GoogleTest)

# Label `integration`: executables that simulate whole MABEL/RABBIT steps many times over
# (periodic orbits, finite-difference references of step maps, solves); everything else is
# `unit`. The sanitizer configuration runs the unit label only, because the integration tests
# take tens of seconds each in Release and would take the better part of an hour under ASan.
set(GAIT_INTEGRATION_TESTS test_analysis_mabel test_analysis_rabbit test_hzd_mabel test_hzd_rabbit
    test_gaitopt_nlp test_gaitopt_rabbit_design test_gaitopt_mabel_optimum)
file(GLOB GAIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(test_source ${GAIT_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  # The sanitizer configuration runs only the unit label, so it need not build the rest.
  if(test_name IN_LIST GAIT_INTEGRATION_TESTS AND NOT GAIT_BUILD_INTEGRATION_TESTS)
    continue()
  endif()
  add_executable(${test_name} ${test_source})
  target_link_libraries(${test_name} PRIVATE gait_test_support GTest::gtest_main)
  if(test_name IN_LIST GAIT_INTEGRATION_TESTS)
    set(test_label integration)
  else()
    set(test_label unit)
  endif()
  gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${test_label})
endforeach()

# CLI and packaging tests are shell scripts run by CTest (tests/cli/*.sh).
file(GLOB GAIT_SCRIPT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
foreach(script ${GAIT_SCRIPT_TESTS})
  get_filename_component(script_name ${script} NAME_WE)
  add_test(NAME cli.${script_name}
           COMMAND bash ${script} $<TARGET_FILE:gait_cli> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  set_tests_properties(cli.${script_name} PROPERTIES LABELS cli)
endforeach()

# test_io_hdf5 builds foreign and damaged HDF5 files with the HDF5 C API itself.
if(TARGET test_io_hdf5)
  target_link_libraries(test_io_hdf5 PRIVATE hdf5::hdf5)
endif()
