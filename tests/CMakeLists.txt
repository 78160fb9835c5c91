include(GoogleTest)
# DDS domain ids claimed by lock files, for every test and benchmark that runs DDS.
add_library(graspd_test_domain STATIC test_domain.cc)
target_include_directories(graspd_test_domain PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# Waiting on a service's published status and catalogue, for tests that run one.
if(TARGET grasp_client)
  add_library(graspd_test_client STATIC test_client.cc)
  target_include_directories(graspd_test_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(graspd_test_client PUBLIC grasp_client)
endif()
# Every tests/*_test.cc is its own GoogleTest binary, registered with CTest.
file(GLOB GRASP_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_source ${GRASP_UNIT_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  add_executable(${test_name} ${test_source})
  target_include_directories(${test_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${test_name} PRIVATE grasp_core GTest::gtest_main Qhull::qhull_r)
  set_target_properties(${test_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  if(test_name MATCHES "_command_test$")
    add_dependencies(${test_name} graspctl)  # these run the graspctl binary
  endif()
  gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "GRASPD_SOURCE_DIR=${PROJECT_SOURCE_DIR}" TIMEOUT 300)
endforeach()
if(TARGET graspd_service)
  add_subdirectory(service)
endif()
add_subdirectory(integration)
add_subdirectory(interop)
