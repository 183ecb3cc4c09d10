cmake_minimum_required(VERSION 3.22)
project(gsscale VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GSS_BUILD_TESTS "Build the Catch2 test suite" ON)
option(GSS_BUILD_APPS "Build the command-line programs" ON)
option(GSS_SANITIZE "Build our code with AddressSanitizer + UndefinedBehaviorSanitizer (scripts/test.sh --sanitize)" OFF)
option(GSS_FUZZ "Build the libFuzzer targets in test/fuzz (needs clang; scripts/fuzz.sh)" OFF)

# Where the read-only shared data lives (tests that need it skip when it is absent).
set(GSS_SHARED_DATA "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH "gsscale shared test data")

include(third_party/dependencies.cmake)
add_subdirectory(cl)
add_subdirectory(lib)
if(GSS_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(GSS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(test)
endif()
