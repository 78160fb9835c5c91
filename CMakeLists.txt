cmake_minimum_required(VERSION 3.22)
# C is enabled because Cyclone's idlc emits C type support for the IDL.
project(graspd VERSION 0.6.0 DESCRIPTION "Grasp-planning service for multi-fingered hands" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(GRASPD_BUILD_TESTS "Build the test suite" ON)
option(GRASPD_BUILD_BENCHMARKS "Build the benchmarks" ON)
option(GRASPD_BUILD_SERVICE "Build the DDS service and online clients" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Threads REQUIRED)
find_package(assimp REQUIRED)
find_package(Qhull REQUIRED)  # convex-hull reference in tests and benchmarks only

add_compile_options(-Wall -Wextra -Wpedantic)
# The project's assert()s check its own invariants, none of them in a per-set
# loop: kept in every build type, so that the tests and CI (Release builds) run
# them. Eigen's own per-coefficient checks stay off.
add_compile_options(-UNDEBUG)
add_compile_definitions(EIGEN_NO_DEBUG)

add_subdirectory(core)
if(GRASPD_BUILD_SERVICE)
  find_package(CycloneDDS REQUIRED)
  add_subdirectory(idl)
  add_subdirectory(service)
endif()
add_subdirectory(clients)

if(GRASPD_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(GRASPD_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(tests/bench)
endif()
