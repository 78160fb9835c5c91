# grasp_client: RAII wrappers on the Cyclone DDS C API, the wire codec of graspd's
# IDL types and grasp::Client; shared by graspd (service/) and the online clients.
if(TARGET graspd_types)
  add_library(grasp_client STATIC
    grasp/dds_entities.cc
    grasp/service_types.cc
    grasp/wire_codec.cc
    grasp/client.cc)
  target_include_directories(grasp_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(grasp_client PUBLIC grasp_core graspd_types CycloneDDS::ddsc Threads::Threads)
  # Where an installed graspd finds its loopback DDS configuration.
  include(GNUInstallDirs)
  target_compile_definitions(grasp_client PRIVATE
    GRASPD_INSTALL_DDS_CONFIG="${CMAKE_INSTALL_FULL_DATADIR}/graspd/cyclonedds-loopback.xml"
    GRASPD_SOURCE_DDS_CONFIG="${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml")
endif()

# graspctl: one binary, one source file per verb family (see graspctl/commands.h).
file(GLOB GRASPCTL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/graspctl/*.cc)
add_executable(graspctl ${GRASPCTL_SOURCES})
target_link_libraries(graspctl PRIVATE grasp_core nlohmann_json::nlohmann_json)
if(TARGET grasp_client)
  target_link_libraries(graspctl PRIVATE grasp_client)
endif()
include(GNUInstallDirs)
install(TARGETS graspctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
