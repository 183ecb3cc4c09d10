# An outside project that uses the installed gsscale package and nothing else: configure it with
# -DCMAKE_PREFIX_PATH=<install prefix>. Built and run by the ctest test package:consumer
# (test/consumer/run_consumer.cmake), which copies this folder out of the source tree first.
cmake_minimum_required(VERSION 3.22)
project(gsscale_consumer LANGUAGES CXX)

find_package(gsscale CONFIG REQUIRED)
message(STATUS "gsscale ${gsscale_VERSION} from ${gsscale_DIR} (shared: ${gsscale_SHARED_LIBS})")

add_executable(gsscale_consumer main.cpp)
target_link_libraries(gsscale_consumer PRIVATE gsscale::gsscale)
target_compile_definitions(gsscale_consumer PRIVATE GSS_EXPECTED_VERSION="${gsscale_VERSION}")
