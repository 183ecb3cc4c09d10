# ctest package:consumer (cmake -P): installs the gsscale build BUILD_DIR to a fresh prefix under WORK_DIR,
# copies the consumer project (CONSUMER_SOURCE) out of the source tree, configures it with only
# CMAKE_PREFIX_PATH=<prefix> (no package registry, no path into the gsscale source or build tree), builds
# and runs it: the checks of main.cpp, then (with the synth component) a tiny synthetic capture trained and
# rendered by the docs/api.md example. Arguments: BUILD_DIR WORK_DIR CONSUMER_SOURCE GENERATOR CXX_COMPILER
# [CONFIG] [EXPECT_APPS] [EXPECT_SYNTH].
foreach(var BUILD_DIR WORK_DIR CONSUMER_SOURCE GENERATOR CXX_COMPILER)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run_consumer.cmake: -D${var}=... is required")
  endif()
endforeach()
if(NOT CONFIG)
  set(CONFIG Release)
endif()

set(prefix "${WORK_DIR}/prefix")
set(src "${WORK_DIR}/src")
set(bin "${WORK_DIR}/build")
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}")
  endif()
  message(STATUS "${what}: ok")
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

run("install to ${prefix}" "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}" --config "${CONFIG}")
foreach(f lib/cmake/gsscale/gsscaleConfig.cmake lib/cmake/gsscale/gsscaleConfigVersion.cmake
          lib/cmake/gsscale/gsscaleTargets.cmake include/gsscale/gsscale.h include/gsscale/export.h
          include/gsscale/version_config.h bin/gsscale-info bin/gsscale-train
          lib/cmake/gsscale/gsscaleSynthTargets.cmake include/gsscale/synth.h)
  if((f MATCHES "^bin/" AND NOT EXPECT_APPS) OR (f MATCHES "[Ss]ynth" AND NOT EXPECT_SYNTH))
    continue()
  endif()
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "the install lacks ${f}")
  endif()
endforeach()

# Only the public headers are installed: include/gsscale/*.h, nothing below it and nothing beside it.
file(GLOB_RECURSE installed_headers RELATIVE "${prefix}/include" "${prefix}/include/*")
foreach(h IN LISTS installed_headers)
  if(NOT h MATCHES "^gsscale/[a-z_0-9]+\\.h$")
    message(FATAL_ERROR "the install holds a header outside the public API: include/${h}")
  endif()
endforeach()
list(LENGTH installed_headers n_headers)
message(STATUS "${n_headers} public headers installed, no others")

file(COPY "${CONSUMER_SOURCE}/CMakeLists.txt" "${CONSUMER_SOURCE}/main.cpp" "${CONSUMER_SOURCE}/train_and_render.cpp"
          "${CONSUMER_SOURCE}/make_capture.cpp" DESTINATION "${src}")
run("configure the consumer" "${CMAKE_COMMAND}" -S "${src}" -B "${bin}" -G "${GENERATOR}"
    "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}" "-DCMAKE_BUILD_TYPE=${CONFIG}" "-DCMAKE_PREFIX_PATH=${prefix}"
    -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF -DCMAKE_FIND_USE_SYSTEM_PACKAGE_REGISTRY=OFF)
message(STATUS "${last_output}")
file(STRINGS "${bin}/CMakeCache.txt" found REGEX "^gsscale_DIR:")
if(NOT found STREQUAL "gsscale_DIR:PATH=${prefix}/lib/cmake/gsscale")
  message(FATAL_ERROR "the consumer found gsscale elsewhere: ${found}")
endif()
run("build the consumer" "${CMAKE_COMMAND}" --build "${bin}" --config "${CONFIG}")

find_program(consumer gsscale_consumer PATHS "${bin}" "${bin}/${CONFIG}" NO_DEFAULT_PATH REQUIRED)
execute_process(COMMAND "${consumer}" "${WORK_DIR}/torus.png" WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "gsscale_consumer failed (${rc})")
endif()

find_program(example gsscale_train_and_render PATHS "${bin}" "${bin}/${CONFIG}" NO_DEFAULT_PATH REQUIRED)
if(EXPECT_SYNTH)
  find_program(make_capture gsscale_make_capture PATHS "${bin}" "${bin}/${CONFIG}" NO_DEFAULT_PATH)
  if(NOT make_capture)
    message(FATAL_ERROR "the consumer did not find the synth component (gsscale_make_capture was not built)")
  endif()
  run("gsscale::synth: a tiny capture" "${make_capture}" "${WORK_DIR}/capture")
  message(STATUS "${last_output}")
  # The example trains in its working folder (out/) and writes view.png there.
  set(example_dir "${WORK_DIR}/example")
  file(MAKE_DIRECTORY "${example_dir}")
  execute_process(COMMAND "${example}" "${WORK_DIR}/capture" 30 WORKING_DIRECTORY "${example_dir}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  message(STATUS "${out}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "the train-and-render example failed (${rc})")
  endif()
  foreach(f out/point_cloud.ply out/metrics.json view.png)
    if(NOT EXISTS "${example_dir}/${f}")
      message(FATAL_ERROR "the train-and-render example did not write ${f}")
    endif()
  endforeach()
  if(NOT out MATCHES "test PSNR [0-9]")
    message(FATAL_ERROR "the train-and-render example did not report an evaluation")
  endif()
endif()
