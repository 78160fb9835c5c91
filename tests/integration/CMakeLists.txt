# Multi-process integration tests: each GoogleTest binary starts graspd (and
# graspctl) as child processes on private DDS domain ids, over the project's
# loopback DDS configuration. Built only with the service and the client library.
if(NOT (TARGET graspd AND TARGET grasp_client AND TARGET graspctl))
  message(STATUS "integration tests skipped: graspd, grasp_client or graspctl is not built")
  return()
endif()

add_library(graspd_test_harness STATIC harness.cc)
target_link_libraries(graspd_test_harness PUBLIC grasp_client graspd_test_domain graspd_test_client GTest::gtest)
target_compile_definitions(graspd_test_harness PRIVATE
  GRASPD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GRASPD_BIN="$<TARGET_FILE:graspd>"
  GRASPCTL_BIN="$<TARGET_FILE:graspctl>")

file(GLOB GRASP_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_source ${GRASP_INTEGRATION_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  add_executable(${test_name} ${test_source})
  target_link_libraries(${test_name} PRIVATE graspd_test_harness grasp_client GTest::gtest_main)
  target_compile_definitions(${test_name} PRIVATE GRASPD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(${test_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  # The tests run the executables they name; build them first.
  add_dependencies(${test_name} graspd graspctl)
  gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS integration TIMEOUT 120
                                  ENVIRONMENT "GRASPD_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()
