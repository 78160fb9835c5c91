# grasp_core: mechanics and geometry. Knows nothing of DDS.
file(GLOB GRASP_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/grasp/*.cc)
add_library(grasp_core STATIC ${GRASP_CORE_SOURCES})
target_include_directories(grasp_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grasp_core PUBLIC Eigen3::Eigen Threads::Threads nlohmann_json::nlohmann_json PRIVATE assimp::assimp)
set_target_properties(grasp_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# sqrt that need not set errno vectorises: the epsilon bound's support function
# (planner.cc) runs ~10^6 times per plan. Nothing in the core reads errno.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/grasp/planner.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
