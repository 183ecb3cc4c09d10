# The OpenCL C sources are embedded into the library as byte arrays, so programs run from any folder.
set(GSS_CL_SOURCES
  common.cl
  project.cl
  sh.cl
  scan.cl
  bin.cl
  sort.cl
  raster_fwd.cl
  raster_bwd.cl
  loss.cl
  lpips.cl
  adam.cl
  densify.cl
  gather.cl
  cull.cl
  window.cl
  raster_limit.cl
)
set(GSS_CL_PATHS "")
foreach(f IN LISTS GSS_CL_SOURCES)
  list(APPEND GSS_CL_PATHS "${CMAKE_CURRENT_SOURCE_DIR}/${f}")
endforeach()
set(GSS_CL_PATHS "${GSS_CL_PATHS}" PARENT_SCOPE)
set(GSS_CL_EMBED_SCRIPT "${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake" PARENT_SCOPE)
