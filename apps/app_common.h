// What every gsscale app shares: the --device flag and turning exceptions into one clear error line and
// a non-zero exit.
#pragma once
#include <CLI/CLI.hpp>

#include <functional>
#include <string>

namespace gss::app {

// Adds --device (index or substring of "platform: device"; GSS_DEVICE is the fallback).
void add_device_option(CLI::App& app, std::string& device);

// The library's messages name the fields of TrainConfig, DatasetOptions, SynthOptions and Context's
// device_spec; this names the apps' flags instead ("TrainConfig::iterations" -> "--iterations",
// "TrainConfig::offload = none" -> "--offload none").
std::string in_flag_terms(std::string message);

// --device-threads N: a CPU device's (PoCL's) worker threads, through POCL_MAX_PTHREAD_COUNT, which PoCL
// reads once, at platform init: call before the first OpenCL call. n <= 0 leaves PoCL's default (every
// core, or the environment's POCL_MAX_PTHREAD_COUNT).
void set_cpu_device_threads(int n);

// OpenMP's idle workers: libgomp lets them spin for a while after each parallel region (GOMP_SPINCOUNT,
// 300000 pauses by default: milliseconds) before they sleep. With a CPU OpenCL device those cores run the
// device's kernels, enqueued right after (docs/benchmarks.md, "OpenMP's idle workers": the in-step host
// Adam 4.6-5.4 -> 3.5-3.7 ms, the next cull 12.1 -> 5.8-6.1 ms). libgomp reads its settings once, before
// main, so unless the user chose OMP_WAIT_POLICY or GOMP_SPINCOUNT this runs the program again from its
// start (execv of /proc/self/exe, Linux) with OMP_WAIT_POLICY=passive. Call before anything else happens.
// Not under valgrind, whose tools would lose the new image (callgrind profiles: set OMP_WAIT_POLICY).
void prefer_passive_openmp_wait(char** argv);

// Runs prefer_passive_openmp_wait, parses the command line and runs `body`; gss::Error and std::exception become
// "<app>: error: ..." on stderr (in_flag_terms) and exit code 1 (2 for bad flags and gss::InputError).
int run(CLI::App& app, int argc, char** argv, const std::function<void()>& body);

}  // namespace gss::app
