# libgsscale: core (math, scene types, I/O; no OpenCL) -> runtime (the only code touching cl_*) ->
# render (host side of each kernel stage) -> optim, train; api (the public entry points with no other home).
# Includes are rooted here: #include "gsscale/ply.h". The public headers are include/gsscale/*.h (docs/api.md).
#
# Every object file is compiled once, position independent, with only the GSS_API declarations visible
# (-fvisibility=hidden -fvisibility-inlines-hidden), into two OBJECT libraries: gss_core and gss_objects.
# From them:
#   static build (default)   gsscale          libgsscale.a, installed and exported as gsscale::gsscale
#   -DBUILD_SHARED_LIBS=ON   gsscale_shared   libgsscale.so, installed and exported as gsscale::gsscale
#                            gsscale          libgsscale_internal.a, not installed: the tests and apps use
#                                             internals the shared library does not export
# gss_core stays a target of its own for the code that needs no OpenCL (core tests, fuzzers, gsscale_synth).
include(GenerateExportHeader)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Generated headers (gsscale/export.h, gsscale/version_config.h) live here and are installed with the rest.
set(GSS_GENERATED_INCLUDE "${CMAKE_CURRENT_BINARY_DIR}/include")
configure_file(${PROJECT_SOURCE_DIR}/cmake/version_config.h.in "${GSS_GENERATED_INCLUDE}/gsscale/version_config.h" @ONLY)

add_library(gss_core OBJECT
  core/npy.cpp
  core/ply.cpp
  core/image_io.cpp
  core/image_decode.cpp       # a capture's images decoded for training, the area resize
  core/lens.cpp               # lens distortion and undistortion
  core/composite.cpp
  core/procedural.cpp
  core/orbit.cpp
  core/colmap.cpp
  core/colmap_write.cpp
  core/env.cpp                # environment switches and the user cache folder
  core/log.cpp                # the log sink (gsscale/log.h)
  core/transforms.cpp         # Blender / nerfstudio transforms files, parsed from text (fuzzed)
  train/checkpoint_files.cpp  # the checkpoint's files, readable without a device (fuzzed)
  train/schedule.cpp
  train/dataset.cpp           # captures as views (gsscale/dataset.h), with the readers and caches below
  train/capture_source.cpp
  train/colmap_source.cpp
  train/transforms_source.cpp
  train/reduced_images.cpp
  train/image_cache.cpp
  train/init.cpp              # initial Gaussians from points, scene scale
  train/spatial_order.cpp     # the initial Gaussians in Morton order
  scale/partition.cpp         # scale-out cells: the k-d split, margins, views (gsscale/partition.h)
)
target_include_directories(gss_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                           $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                           $<BUILD_INTERFACE:${GSS_GENERATED_INCLUDE}>)
# OpenMP: Dataset::open decodes the images in parallel.
target_link_libraries(gss_core PUBLIC OpenMP::OpenMP_CXX
                               PRIVATE OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json fmt::fmt-header-only
                                       gss_warnings)

# The embedded kernel sources (see cl/CMakeLists.txt): regenerated whenever a .cl file changes. They are
# compiled into the library, so nothing is read from the source tree at run time.
set(GSS_EMBEDDED_CL "${CMAKE_CURRENT_BINARY_DIR}/embedded_cl.cpp")
add_custom_command(
  OUTPUT "${GSS_EMBEDDED_CL}"
  COMMAND ${CMAKE_COMMAND} "-DOUT=${GSS_EMBEDDED_CL}" "-DSOURCES=${GSS_CL_PATHS}" -P "${GSS_CL_EMBED_SCRIPT}"
  DEPENDS ${GSS_CL_PATHS} "${GSS_CL_EMBED_SCRIPT}"
  COMMENT "Embedding OpenCL sources"
  VERBATIM)

add_library(gss_objects OBJECT
  runtime/cl_check.cpp
  runtime/device.cpp
  runtime/ledger.cpp
  runtime/buffer.cpp
  runtime/buffer_pool.cpp
  runtime/program_cache.cpp
  runtime/context.cpp
  runtime/timeline.cpp
  render/lanes.cpp
  render/project.cpp
  render/sh.cpp
  render/scan.cpp
  render/bin.cpp
  render/sort.cpp
  render/raster.cpp
  render/renderer.cpp
  render/gather.cpp
  render/cull_index.cpp
  render/window.cpp
  train/loss.cpp
  optim/adam.cpp
  optim/deferred_adam.cpp
  optim/host_adam_kernels.cpp
  train/model.cpp
  train/densify.cpp
  train/checkpoint.cpp
  train/param_groups.cpp
  train/trainer.cpp
  train/trainer_handle.cpp
  train/evaluate.cpp
  train/lpips.cpp
  train/lpips_weights.cpp
  train/mode_gsscale.cpp
  train/host_threads.cpp
  train/image_split.cpp
  train/mode_baseline.cpp
  train/mode_device.cpp
  train/host_model.cpp
  train/host_appearance.cpp
  train/host_appearance_densify.cpp
  render/render_image.cpp
  api/api.cpp
  ${GSS_EMBEDDED_CL}
)
target_include_directories(gss_objects PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                              $<BUILD_INTERFACE:${GSS_GENERATED_INCLUDE}>)
target_link_libraries(gss_objects PUBLIC gss_opencl OpenMP::OpenMP_CXX Threads::Threads
                                  PRIVATE OpenImageIO::OpenImageIO nlohmann_json::nlohmann_json gss_warnings)

# GSS_API (gsscale/export.h): default visibility for the public classes and functions, whether building
# the library or using it (ELF needs no import/export distinction; GSS_BUILDING_LIBRARY is set for
# completeness).
set_target_properties(gss_core gss_objects PROPERTIES
  POSITION_INDEPENDENT_CODE ON
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  DEFINE_SYMBOL GSS_BUILDING_LIBRARY)
target_compile_definitions(gss_core PRIVATE GSS_BUILDING_LIBRARY)
target_compile_definitions(gss_objects PRIVATE GSS_BUILDING_LIBRARY)
generate_export_header(gss_objects
  BASE_NAME gsscale
  EXPORT_MACRO_NAME GSS_API
  NO_EXPORT_MACRO_NAME GSS_NO_EXPORT
  DEPRECATED_MACRO_NAME GSS_DEPRECATED
  INCLUDE_GUARD_NAME GSS_EXPORT_H
  EXPORT_FILE_NAME "${GSS_GENERATED_INCLUDE}/gsscale/export.h")

# gss_setup_library(TARGET): usage requirements shared by the libraries made from the objects.
function(gss_setup_library target)
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
    $<BUILD_INTERFACE:${GSS_GENERATED_INCLUDE}>
    # Installed: only the public headers, <gsscale/...> from include/.
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(${target} PUBLIC cxx_std_17)
  # nlohmann_json is header-only and used only inside: not part of the installed interface.
  target_link_libraries(${target} PUBLIC gss_opencl OpenMP::OpenMP_CXX Threads::Threads
                                  PRIVATE OpenImageIO::OpenImageIO $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
endfunction()

set(GSS_LIBRARY_OBJECTS $<TARGET_OBJECTS:gss_core> $<TARGET_OBJECTS:gss_objects>)
if(BUILD_SHARED_LIBS)
  add_library(gsscale_shared SHARED ${GSS_LIBRARY_OBJECTS})
  set_target_properties(gsscale_shared PROPERTIES
    OUTPUT_NAME gsscale
    EXPORT_NAME gsscale
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})  # 0.x: a minor release may break the ABI
  gss_setup_library(gsscale_shared)
  set(GSS_PACKAGE_TARGET gsscale_shared)

  add_library(gsscale STATIC ${GSS_LIBRARY_OBJECTS})
  set_target_properties(gsscale PROPERTIES OUTPUT_NAME gsscale_internal)
  gss_setup_library(gsscale)
else()
  add_library(gsscale STATIC ${GSS_LIBRARY_OBJECTS})
  gss_setup_library(gsscale)
  set(GSS_PACKAGE_TARGET gsscale)
endif()
add_library(gsscale::gsscale ALIAS ${GSS_PACKAGE_TARGET})
set(GSS_PACKAGE_TARGET ${GSS_PACKAGE_TARGET} PARENT_SCOPE)

# The OpenCL version macros (CL_TARGET_OPENCL_VERSION=120, ...) travel with the package as gsscale::opencl.
set_target_properties(gss_opencl PROPERTIES EXPORT_NAME opencl)

# Installation: cmake --install <build> [--prefix <dir>] gives
#   lib/libgsscale.{a,so}                      the library (kernels embedded)
#   include/gsscale/gsscale.h, <part>.h        the public headers, export.h and version_config.h
#   lib/libgsscale_synth.a (its header include/gsscale/synth.h)   the synth component (gsscale::synth)
#   lib/cmake/gsscale/                         gsscaleConfig.cmake, gsscaleConfigVersion.cmake, targets
#                                              (gsscaleTargets.cmake, gsscaleSynthTargets.cmake)
#   bin/gsscale-*                              the apps (root CMakeLists.txt)
set(GSS_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/gsscale")
install(TARGETS ${GSS_PACKAGE_TARGET} gss_opencl EXPORT gsscaleTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/gsscale DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(FILES "${GSS_GENERATED_INCLUDE}/gsscale/export.h" "${GSS_GENERATED_INCLUDE}/gsscale/version_config.h"
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gsscale)
install(EXPORT gsscaleTargets NAMESPACE gsscale:: FILE gsscaleTargets.cmake DESTINATION ${GSS_CMAKE_DIR})

set(GSS_PACKAGE_SHARED ${BUILD_SHARED_LIBS})
if(NOT GSS_PACKAGE_SHARED)
  set(GSS_PACKAGE_SHARED OFF)
endif()
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/gsscaleConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/gsscaleConfig.cmake" INSTALL_DESTINATION ${GSS_CMAKE_DIR})
# 0.x: only the same MAJOR.MINOR is compatible (find_package(gsscale 0.1) accepts 0.1.*, not 0.2).
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/gsscaleConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/gsscaleConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/gsscaleConfigVersion.cmake"
        DESTINATION ${GSS_CMAKE_DIR})

# The synthetic capture generator (Embree ray tracing), a library of its own so only gsscale-synth links Embree.
add_subdirectory(synth)

# ...installed as the package component `synth` (find_package(gsscale CONFIG REQUIRED COMPONENTS synth)):
# gsscale::synth, a static archive holding the synth objects and the gss_core objects they use (the shared
# libgsscale does not export those). Its installed interface adds gsscale::gsscale (headers, errors) and
# the link-only Embree, OpenMP and OpenImageIO that the package config finds for the component.
set_target_properties(gsscale_synth PROPERTIES EXPORT_NAME synth POSITION_INDEPENDENT_CODE ON)
target_link_libraries(gsscale_synth INTERFACE $<INSTALL_INTERFACE:gsscale::gsscale>
                                              $<INSTALL_INTERFACE:$<LINK_ONLY:OpenImageIO::OpenImageIO>>)
install(TARGETS gsscale_synth EXPORT gsscaleSynthTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT gsscaleSynthTargets NAMESPACE gsscale:: FILE gsscaleSynthTargets.cmake DESTINATION ${GSS_CMAKE_DIR})
