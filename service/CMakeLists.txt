# graspd daemon: graspd_service (the service as a library, for tests) and graspd.
add_library(graspd_service STATIC
  graspd_service.cc
  model_paths.cc
  reply_cache.h
  service_config.cc
  worker_pool.cc)
target_include_directories(graspd_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(graspd_service PUBLIC grasp_client grasp_core nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(graspd_service PRIVATE GRASPD_VERSION="${PROJECT_VERSION}")

add_executable(graspd graspd_main.cc)
target_link_libraries(graspd PRIVATE graspd_service)

include(GNUInstallDirs)
install(TARGETS graspd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml
              ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-lan.example.xml
        DESTINATION ${CMAKE_INSTALL_DATADIR}/graspd)

# Tests of the service's parts and of graspd with grasp::Client in one process
# (the multi-process tests are in tests/integration).
if(GRASPD_BUILD_TESTS)
  # This directory is added before the top level enables testing; enable it here
  # too, or CTest would not see these tests.
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB GRASPD_SERVICE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.cc)
  foreach(test_source ${GRASPD_SERVICE_TESTS})
    get_filename_component(test_name ${test_source} NAME_WE)
    add_executable(${test_name} ${test_source})
    target_link_libraries(${test_name} PRIVATE graspd_service GTest::gtest_main)
    set_target_properties(${test_name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    gtest_discover_tests(${test_name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
  endforeach()
endif()
