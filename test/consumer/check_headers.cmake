# ctest package:headers (cmake -P): every header that `cmake --install` puts under include/gsscale/ is free
# of `using namespace` at namespace scope, and compiles on its own (the target gss_header_check: one
# generated .cpp per header, built here on demand). Arguments: HEADERS (paths separated by |), BUILD_DIR, CONFIG.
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
