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

// Parses the command line and runs `body`; gss::Error and std::exception become "<app>: error: ..." on
// stderr (in_flag_terms) and exit code 1 (2 for bad flags and gss::InputError).
int run(CLI::App& app, int argc, char** argv, const std::function<void()>& body);

}  // namespace gss::app
