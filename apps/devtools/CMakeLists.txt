# gsscale_devtools: what only the developer tools and tests use (golden sets, the raster ceiling's kernel),
# kept out of libgsscale and not installed; its kernels (cl/devtools/) are embedded here.
set(GSS_DEVTOOLS_EMBEDDED_CL "${CMAKE_CURRENT_BINARY_DIR}/devtools_cl.cpp")
add_custom_command(
  OUTPUT "${GSS_DEVTOOLS_EMBEDDED_CL}"
  COMMAND ${CMAKE_COMMAND} "-DOUT=${GSS_DEVTOOLS_EMBEDDED_CL}" "-DSOURCES=${GSS_DEVTOOLS_CL_PATHS}"
          "-DBASE=${GSS_CL_DIR}" -DFUNCTION=devtools_kernel_sources -P "${GSS_CL_EMBED_SCRIPT}"
  DEPENDS ${GSS_DEVTOOLS_CL_PATHS} "${GSS_CL_EMBED_SCRIPT}"
  COMMENT "Embedding the developer tools' OpenCL sources"
  VERBATIM)
add_library(gsscale_devtools STATIC golden.cpp kernels.cpp "${GSS_DEVTOOLS_EMBEDDED_CL}")
target_include_directories(gsscale_devtools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(gsscale_devtools PUBLIC gsscale PRIVATE nlohmann_json::nlohmann_json gss_warnings)
