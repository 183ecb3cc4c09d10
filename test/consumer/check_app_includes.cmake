# ctest package:app-includes (cmake -P): the user-facing apps (SOURCES, separated by |) are thin users of the
# public API: they include no internal header ("core/...", "runtime/...", "render/...", "optim/...",
# "train/...", "synth/..."), only <gsscale/...>, the standard library, CLI11 and apps/app_common.h.
# gsscale-golden and gsscale-bench are developer tools that may (docs/api.md, "The apps and the API").
string(REPLACE "|" ";" SOURCES "${SOURCES}")
set(bad "")
foreach(f IN LISTS SOURCES)
  file(STRINGS "${f}" lines REGEX "^[ \t]*#[ \t]*include[ \t]*[\"<](core|runtime|render|optim|train|synth)/")
  foreach(line IN LISTS lines)
    list(APPEND bad "${f}: ${line}")
  endforeach()
endforeach()
if(bad)
  string(REPLACE ";" "\n  " bad "${bad}")
  message(FATAL_ERROR "apps that include internal headers (use <gsscale/...>):\n  ${bad}")
endif()
list(LENGTH SOURCES n)
message(STATUS "${n} app sources include only public headers")
