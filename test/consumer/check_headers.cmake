# ctest package:headers (cmake -P): every header of the library, public or private, is free of
# `using namespace` at namespace scope and compiles on its own (the target gss_header_check: one generated
# .cpp per header, built here on demand); the public ones include no private ones. Arguments: HEADERS (paths separated by |),
# PUBLIC_HEADERS (the subset under lib/include), BUILD_DIR, CONFIG.
string(REPLACE "|" ";" HEADERS "${HEADERS}")
set(bad "")
foreach(h IN LISTS HEADERS)
  file(STRINGS "${h}" lines REGEX "^[ \t]*using[ \t]+namespace[ \t]")
  if(lines)
    list(APPEND bad "${h}: ${lines}")
  endif()
endforeach()
if(bad)
  string(REPLACE ";" "\n  " bad "${bad}")
  message(FATAL_ERROR "headers with `using namespace`:\n  ${bad}")
endif()
# The public headers (PUBLIC_HEADERS) include only each other and system headers, so the install needs
# nothing else.
string(REPLACE "|" ";" PUBLIC_HEADERS "${PUBLIC_HEADERS}")
foreach(h IN LISTS PUBLIC_HEADERS)
  file(STRINGS "${h}" includes REGEX "^[ \t]*#[ \t]*include[ \t]*\"")
  foreach(line IN LISTS includes)
    if(NOT line MATCHES "#[ \t]*include[ \t]*\"gsscale/[a-z_0-9]+\\.h\"")
      list(APPEND bad "${h}: ${line}")
    endif()
  endforeach()
endforeach()
if(bad)
  string(REPLACE ";" "\n  " bad "${bad}")
  message(FATAL_ERROR "public headers that include private ones:\n  ${bad}")
endif()

list(LENGTH HEADERS n)
message(STATUS "${n} headers without `using namespace`")

if(NOT CONFIG)
  set(CONFIG Release)
endif()
execute_process(COMMAND "${CMAKE_COMMAND}" --build "${BUILD_DIR}" --target gss_header_check --config "${CONFIG}"
                RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "a header does not compile on its own (see above)")
endif()
