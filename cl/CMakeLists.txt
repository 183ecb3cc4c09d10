# The OpenCL C sources are embedded into the library as byte arrays, so programs run from any folder.
set(GSS_CL_SOURCES
  common.cl
  lanes.cl
  projection_math.cl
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
  cull_cell.cl
  cull.cl
  window.cl
  image_split.cl
)
set(GSS_CL_PATHS "")
foreach(f IN LISTS GSS_CL_SOURCES)
  list(APPEND GSS_CL_PATHS "${CMAKE_CURRENT_SOURCE_DIR}/${f}")
endforeach()
set(GSS_CL_PATHS "${GSS_CL_PATHS}" PARENT_SCOPE)
# The developer tools' kernels (apps/devtools), embedded into gsscale_devtools, not the library.
set(GSS_DEVTOOLS_CL_PATHS "${CMAKE_CURRENT_SOURCE_DIR}/devtools/covariance.cl"
                          "${CMAKE_CURRENT_SOURCE_DIR}/devtools/raster_limit.cl" PARENT_SCOPE)
set(GSS_CL_DIR "${CMAKE_CURRENT_SOURCE_DIR}" PARENT_SCOPE)
set(GSS_CL_EMBED_SCRIPT "${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake" PARENT_SCOPE)
