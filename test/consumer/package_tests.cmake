# The library as a package (docs/api.md), included from test/CMakeLists.txt. Label "package".
#   package:headers   every header compiles alone and has no `using namespace`; public ones include no private ones
#   package:consumer  install this build to a temporary prefix, build test/consumer against it, run it
#   package:docs-example  docs/api.md shows test/consumer/train_and_render.cpp (which package:consumer runs)
#   package:app-includes  the user-facing apps include only <gsscale/...> of the library's headers
#   package:exports   (shared builds) libgsscale.so exports the public API and nothing else of gsscale

# One generated translation unit per installed header, each including its header twice (guard check).
set(_gss_hc_dir "${CMAKE_CURRENT_BINARY_DIR}/header_check")
set(_gss_lib "${PROJECT_SOURCE_DIR}/lib")
file(GLOB _gss_hc_public CONFIGURE_DEPENDS RELATIVE "${_gss_lib}/include" "${_gss_lib}/include/gsscale/*.h")
file(GLOB _gss_hc_internal CONFIGURE_DEPENDS RELATIVE "${_gss_lib}"
     "${_gss_lib}/core/*.h" "${_gss_lib}/runtime/*.h" "${_gss_lib}/render/*.h" "${_gss_lib}/optim/*.h"
     "${_gss_lib}/train/*.h")
set(_gss_hc_sources "")
set(_gss_hc_paths "")
foreach(_h IN LISTS _gss_hc_public _gss_hc_internal ITEMS gsscale/export.h gsscale/version_config.h)
  string(MAKE_C_IDENTIFIER "${_h}" _id)
  file(CONFIGURE OUTPUT "${_gss_hc_dir}/${_id}.cpp" CONTENT "#include \"${_h}\"\n#include \"${_h}\"\n")
  list(APPEND _gss_hc_sources "${_gss_hc_dir}/${_id}.cpp")
endforeach()
foreach(_h IN LISTS _gss_hc_public)
  list(APPEND _gss_hc_paths "${_gss_lib}/include/${_h}")
endforeach()
foreach(_h IN LISTS _gss_hc_internal)
  list(APPEND _gss_hc_paths "${_gss_lib}/${_h}")
endforeach()
set(_gss_hc_public_paths "")
foreach(_h IN LISTS _gss_hc_public)
  list(APPEND _gss_hc_public_paths "${_gss_lib}/include/${_h}")
endforeach()
string(REPLACE ";" "|" _gss_hc_paths "${_gss_hc_paths}")  # one ctest argument
string(REPLACE ";" "|" _gss_hc_public_paths "${_gss_hc_public_paths}")
add_library(gss_header_check OBJECT EXCLUDE_FROM_ALL ${_gss_hc_sources})
target_link_libraries(gss_header_check PRIVATE gsscale::gsscale gss_warnings)
add_test(NAME package:headers
         COMMAND ${CMAKE_COMMAND} "-DHEADERS=${_gss_hc_paths}" "-DPUBLIC_HEADERS=${_gss_hc_public_paths}"
                 "-DBUILD_DIR=${CMAKE_BINARY_DIR}" "-DCONFIG=$<CONFIG>"
                 -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_headers.cmake")
set_tests_properties(package:headers PROPERTIES LABELS package TIMEOUT 600)

# Not in a GSS_SANITIZE build: its installed static archive holds ASan/UBSan-instrumented code, which an
# uninstrumented outside project cannot link (a property of the sanitizers, not of the package).
if(NOT GSS_SANITIZE)
  add_test(NAME package:consumer
           COMMAND ${CMAKE_COMMAND} "-DBUILD_DIR=${CMAKE_BINARY_DIR}" "-DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/package-consumer"
                   "-DCONSUMER_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/consumer" "-DGENERATOR=${CMAKE_GENERATOR}"
                   "-DCXX_COMPILER=${CMAKE_CXX_COMPILER}" "-DCONFIG=$<CONFIG>" "-DEXPECT_APPS=${GSS_BUILD_APPS}"
                   -DEXPECT_SYNTH=ON
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake")
  set_tests_properties(package:consumer PROPERTIES LABELS package TIMEOUT 300)
endif()

add_test(NAME package:docs-example
         COMMAND ${CMAKE_COMMAND} "-DDOC=${PROJECT_SOURCE_DIR}/docs/api.md"
                 "-DEXAMPLE=${CMAKE_CURRENT_SOURCE_DIR}/consumer/train_and_render.cpp"
                 -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_docs_example.cmake")
set_tests_properties(package:docs-example PROPERTIES LABELS package)

set(_gss_app_sources "")
foreach(_f gsscale-info.cpp gsscale-render.cpp gsscale-train.cpp gsscale-synth.cpp app_common.cpp app_common.h)
  list(APPEND _gss_app_sources "${PROJECT_SOURCE_DIR}/apps/${_f}")
endforeach()
string(REPLACE ";" "|" _gss_app_sources "${_gss_app_sources}")
add_test(NAME package:app-includes
         COMMAND ${CMAKE_COMMAND} "-DSOURCES=${_gss_app_sources}"
                 -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_app_includes.cmake")
set_tests_properties(package:app-includes PROPERTIES LABELS package)

if(BUILD_SHARED_LIBS)
  add_test(NAME package:exports
           COMMAND ${CMAKE_COMMAND} "-DLIBRARY=$<TARGET_FILE:${GSS_PACKAGE_TARGET}>" "-DNM=${CMAKE_NM}"
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_exports.cmake")
  set_tests_properties(package:exports PROPERTIES LABELS package)
endif()
