# Benchmarks: separate binaries that print figures (never run as tests).
add_executable(bench_force_closure force_closure_bench.cc)
target_include_directories(bench_force_closure PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(bench_force_closure PRIVATE grasp_core Qhull::qhull_r)
