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
target_include_directories(gsscale_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gsscale_synth PUBLIC gss_core PRIVATE embree OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json gss_warnings)
