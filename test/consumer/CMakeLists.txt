# An outside project that uses the installed gsscale package and nothing else: configure it with
# -DCMAKE_PREFIX_PATH=<install prefix>. Built and run by the ctest test package:consumer
# (test/consumer/run_consumer.cmake), which copies this folder out of the source tree first.
cmake_minimum_required(VERSION 3.22)
project(gsscale_consumer LANGUAGES CXX)

find_package(gsscale CONFIG REQUIRED OPTIONAL_COMPONENTS synth)
message(STATUS "gsscale ${gsscale_VERSION} from ${gsscale_DIR} (shared: ${gsscale_SHARED_LIBS}, synth: ${gsscale_synth_FOUND})")

add_executable(gsscale_consumer main.cpp)
target_link_libraries(gsscale_consumer PRIVATE gsscale::gsscale)
target_compile_definitions(gsscale_consumer PRIVATE GSS_EXPECTED_VERSION="${gsscale_VERSION}")

# The docs/api.md example: train a capture, render a view.
add_executable(gsscale_train_and_render train_and_render.cpp)
target_link_libraries(gsscale_train_and_render PRIVATE gsscale::gsscale)

# The optional component: a tiny synthetic capture for the example to train on.
if(gsscale_synth_FOUND)
  add_executable(gsscale_make_capture make_capture.cpp)
  target_link_libraries(gsscale_make_capture PRIVATE gsscale::synth)
endif()
