# gsscale_synth: procedural scenes ray traced with Embree into COLMAP captures.
find_package(embree 3 REQUIRED)
add_library(gsscale_synth STATIC
  synth.cpp
  effects.cpp
  mesh.cpp
  scenes.cpp
  capture.cpp
  tracer.cpp
  shading.cpp
  render.cpp
  tracks.cpp
)
# Build-tree-only parts are wrapped in BUILD_INTERFACE: the installed gsscale::synth (lib/CMakeLists.txt)
# carries the gss_core objects in its archive and links gsscale::gsscale instead.
target_include_directories(gsscale_synth PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/..>)
target_link_libraries(gsscale_synth PUBLIC $<BUILD_INTERFACE:gss_core>
                                    PRIVATE embree OpenMP::OpenMP_CXX $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>
                                            $<BUILD_INTERFACE:gss_warnings>)
