# Finds every dependency; a missing one stops configuration naming the Debian package.
# scripts/install-deps.sh installs all of them.
macro(gait_require found_var debian_package what)
  if(NOT ${found_var})
    message(FATAL_ERROR "gait needs ${what}: install the Debian package '${debian_package}' "
                        "(or run scripts/install-deps.sh)")
  endif()
endmacro()

find_package(Eigen3 3.4 NO_MODULE QUIET)
gait_require(Eigen3_FOUND libeigen3-dev "Eigen 3.4")

find_package(PkgConfig QUIET)
gait_require(PKG_CONFIG_FOUND pkg-config "pkg-config")
pkg_check_modules(IPOPT QUIET IMPORTED_TARGET ipopt)
gait_require(IPOPT_FOUND coinor-libipopt-dev "Ipopt")
pkg_check_modules(CAIRO QUIET IMPORTED_TARGET cairo)
gait_require(CAIRO_FOUND libcairo2-dev "cairo")

find_package(SUNDIALS CONFIG QUIET COMPONENTS cvodes nvecserial sunmatrixdense sunlinsoldense)
gait_require(SUNDIALS_FOUND libsundials-dev "SUNDIALS (CVODES)")

find_package(NLopt CONFIG QUIET)
gait_require(NLopt_FOUND libnlopt-cxx-dev "NLopt")

find_package(HDF5 QUIET COMPONENTS C CXX)
gait_require(HDF5_FOUND libhdf5-dev "HDF5 (C and C++)")

find_package(CLI11 CONFIG QUIET)
gait_require(CLI11_FOUND libcli11-dev "CLI11")
find_package(tomlplusplus CONFIG QUIET)
gait_require(tomlplusplus_FOUND libtomlplusplus-dev "toml++")
find_package(nlohmann_json CONFIG QUIET)
gait_require(nlohmann_json_FOUND nlohmann-json3-dev "nlohmann-json")

if(GAIT_BUILD_TESTS)
  find_package(GTest CONFIG QUIET)
  gait_require(GTest_FOUND libgtest-dev "GoogleTest")
endif()
if(GAIT_BUILD_BENCH)
  find_package(benchmark CONFIG QUIET)
  gait_require(benchmark_FOUND libbenchmark-dev "Google Benchmark")
endif()
