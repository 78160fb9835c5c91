# Tests of the service's parts and of graspd with grasp::Client in one process
# (the multi-process tests are in tests/integration).
file(GLOB GRASPD_SERVICE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_source ${GRASPD_SERVICE_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  add_executable(${test_name} ${test_source})
  target_link_libraries(${test_name} PRIVATE graspd_service graspd_test_domain graspd_test_client GTest::gtest_main)
  set_target_properties(${test_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endforeach()
# mesh_sandbox_test starts the real mesh parser, found by its path in the build.
if(TARGET mesh_sandbox_test)
  add_dependencies(mesh_sandbox_test graspd-mesh-parser)
  target_compile_definitions(mesh_sandbox_test PRIVATE
                             GRASPD_MESH_PARSER_PATH="$<TARGET_FILE:graspd-mesh-parser>")
endif()
