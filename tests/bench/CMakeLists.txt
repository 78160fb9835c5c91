# Benchmarks: separate binaries that print figures (never run as tests).
add_executable(bench_force_closure force_closure_bench.cc)
target_include_directories(bench_force_closure PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(bench_force_closure PRIVATE grasp_core Qhull::qhull_r)
# DDS overhead: starts its own graspd child; needs the service and the client library.
if(TARGET grasp_client AND TARGET graspd)
  if(NOT TARGET graspd_test_domain)  # benchmarks built without the tests
    add_library(graspd_test_domain STATIC ${PROJECT_SOURCE_DIR}/tests/test_domain.cc)
    target_include_directories(graspd_test_domain PUBLIC ${PROJECT_SOURCE_DIR}/tests)
  endif()
  add_executable(bench_dds dds_bench.cc)
  target_link_libraries(bench_dds PRIVATE grasp_client grasp_core graspd_test_domain)
  target_compile_definitions(bench_dds PRIVATE GRASPD_BIN="$<TARGET_FILE:graspd>"
                                               GRASPD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(bench_dds graspd)
endif()
add_executable(bench_plan plan_bench.cc)
target_link_libraries(bench_plan PRIVATE grasp_core)
# Cost of parsing meshes in the graspd-mesh-parser child instead of in process.
if(TARGET graspd_mesh_sandbox)
  add_executable(bench_mesh_sandbox mesh_sandbox_bench.cc)
  target_link_libraries(bench_mesh_sandbox PRIVATE graspd_mesh_sandbox)
  target_compile_definitions(bench_mesh_sandbox PRIVATE
                             GRASPD_MESH_PARSER_PATH="$<TARGET_FILE:graspd-mesh-parser>")
  add_dependencies(bench_mesh_sandbox graspd-mesh-parser)
endif()
