# graspd daemon: graspd_service (the service as a library, for tests) and graspd.
add_library(graspd_service STATIC
  graspd_service.cc
  model_paths.cc
  object_names.cc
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

# Meshes from requests are parsed by assimp in a child process (mesh_sandbox.h);
# graspd-mesh-parser is that child, installed next to graspd, where graspd looks.
add_library(graspd_mesh_sandbox STATIC mesh_sandbox.cc mesh_parser_protocol.cc)
target_include_directories(graspd_mesh_sandbox PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(graspd_mesh_sandbox PUBLIC grasp_core)
add_executable(graspd-mesh-parser mesh_parser_main.cc mesh_parser_protocol.cc)
target_link_libraries(graspd-mesh-parser PRIVATE grasp_core)
target_link_libraries(graspd_service PUBLIC graspd_mesh_sandbox)
add_dependencies(graspd_service graspd-mesh-parser)
# Tests that run the service in their own process look next to themselves too.
if(GRASPD_BUILD_TESTS)
  add_custom_command(TARGET graspd-mesh-parser POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/tests
    COMMAND ${CMAKE_COMMAND} -E copy_if_different $<TARGET_FILE:graspd-mesh-parser> ${CMAKE_BINARY_DIR}/tests/)
endif()
install(TARGETS graspd-mesh-parser RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
