# graspctl: one binary, one source file per verb family (see graspctl/commands.h).
file(GLOB GRASPCTL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/graspctl/*.cc)
add_executable(graspctl ${GRASPCTL_SOURCES})
target_link_libraries(graspctl PRIVATE grasp_core nlohmann_json::nlohmann_json)
if(TARGET grasp_client)
  target_link_libraries(graspctl PRIVATE grasp_client)
endif()
