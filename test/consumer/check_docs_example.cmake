# ctest package:docs-example (cmake -P): the example in DOC (docs/api.md) is EXAMPLE
# (test/consumer/train_and_render.cpp, built and run by package:consumer) verbatim, from its first
# #include line to its end, inside a ```cpp block. So the guide's example is code that compiles and runs.
foreach(var DOC EXAMPLE)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "check_docs_example.cmake: -D${var}=... is required")
  endif()
endforeach()
file(READ "${DOC}" doc)
file(READ "${EXAMPLE}" example)
# The file's leading comment talks about the tests; the guide shows the code from the first #include.
string(FIND "${example}" "#include" start)
if(start LESS 0)
  message(FATAL_ERROR "${EXAMPLE} has no #include line")
endif()
string(SUBSTRING "${example}" ${start} -1 code)
string(FIND "${doc}" "```cpp\n${code}```" at)
if(at LESS 0)
  message(FATAL_ERROR "${DOC} does not show ${EXAMPLE} (from its first #include) verbatim in a ```cpp block; "
                      "copy the file into the guide")
endif()
message(STATUS "${DOC} shows ${EXAMPLE} verbatim")
