# DDS types, generated with Cyclone's idlc into C type support (graspd.h/.c).
# graspd_types is a static library so that the generated C is compiled once.
idlc_generate(TARGET graspd_idl_generated FILES ${CMAKE_CURRENT_SOURCE_DIR}/graspd.idl)
add_library(graspd_types STATIC)
target_link_libraries(graspd_types PRIVATE graspd_idl_generated PUBLIC CycloneDDS::ddsc)
target_include_directories(graspd_types PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(graspd_types PROPERTIES POSITION_INDEPENDENT_CODE ON)
# idlc's C does not compile cleanly under -Wpedantic; it is not ours to fix.
target_compile_options(graspd_types PRIVATE -w)
