// Every exception gsscale throws derives from gss::Error (itself a std::runtime_error):
//   gss::InputError        malformed user input (a file, a flag, a value); the message names it
//   gss::ClError           a failed OpenCL call; code() is the cl_int status
//   gss::OutOfDeviceMemory a device allocation past the context's ledger budget
#pragma once
#include "core/error.h"
#include "runtime/cl_check.h"
#include "runtime/ledger.h"
