# libgsscale: core (math, scene types, I/O; no OpenCL) -> runtime (the only code touching cl_*) ->
# render (host side of each kernel stage). Includes are rooted here: #include "core/ply.h".
add_library(gss_core STATIC
  core/npy.cpp
  core/ply.cpp
  core/image_io.cpp
  core/procedural.cpp
  core/orbit.cpp
  core/colmap.cpp
  core/colmap_write.cpp
)
target_include_directories(gss_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gss_core PRIVATE OpenImageIO::OpenImageIO gss_warnings)
set_target_properties(gss_core PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The embedded kernel sources (see cl/CMakeLists.txt): regenerated whenever a .cl file changes.
set(GSS_EMBEDDED_CL "${CMAKE_CURRENT_BINARY_DIR}/embedded_cl.cpp")
add_custom_command(
  OUTPUT "${GSS_EMBEDDED_CL}"
  COMMAND ${CMAKE_COMMAND} "-DOUT=${GSS_EMBEDDED_CL}" "-DSOURCES=${GSS_CL_PATHS}" -P "${GSS_CL_EMBED_SCRIPT}"
  DEPENDS ${GSS_CL_PATHS} "${GSS_CL_EMBED_SCRIPT}"
  COMMENT "Embedding OpenCL sources"
  VERBATIM)

add_library(gsscale
  runtime/cl_check.cpp
  runtime/device.cpp
  runtime/ledger.cpp
  runtime/buffer.cpp
  runtime/program_cache.cpp
  runtime/context.cpp
  render/project.cpp
  render/sh.cpp
  render/scan.cpp
  render/bin.cpp
  render/sort.cpp
  render/raster.cpp
  render/renderer.cpp
  render/golden.cpp
  render/gather.cpp
  train/loss.cpp
  optim/adam.cpp
  optim/deferred_adam.cpp
  train/model.cpp
  train/dataset.cpp
  train/init.cpp
  train/densify.cpp
  train/checkpoint.cpp
  train/trainer.cpp
  train/step_gsscale.cpp
  train/host_appearance.cpp
  render/render_image.cpp
  ${GSS_EMBEDDED_CL}
)
add_library(gsscale::gsscale ALIAS gsscale)
target_include_directories(gsscale PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gsscale PUBLIC gss_core gss_opencl OpenMP::OpenMP_CXX Threads::Threads
                              PRIVATE OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json gss_warnings)

# The synthetic capture generator (Embree ray tracing), a library of its own so only gsscale-synth links Embree.
add_subdirectory(synth)
