# The float64 CPU references: plain loops, the authority for the OpenCL kernels.
add_library(gss_reference STATIC
  project_ref.cpp
  sh_ref.cpp
  bin_ref.cpp
  raster_ref.cpp
  raster_problem.cpp
  render_ref.cpp
  loss_ref.cpp
  lpips_ref.cpp
  adam_ref.cpp
  densify_ref.cpp
  split_ref.cpp)
target_include_directories(gss_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gss_reference PRIVATE gss_warnings)
