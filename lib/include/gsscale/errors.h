// Every exception gsscale throws derives from gss::Error (itself a std::runtime_error), so callers can
// catch one type; the message names the file, shape or value that is wrong:
//   gss::InputError        malformed user input (a file, a flag, a value)
//   gss::ClError           a failed OpenCL call; code() is its cl_int status
//   gss::OutOfDeviceMemory a device allocation past the context's budget, or one the driver refused
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>

#include "gsscale/export.h"

namespace gss {

class GSS_API Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

class GSS_API InputError : public Error {
 public:
  explicit InputError(const std::string& what) : Error(what) {}
};

class GSS_API ClError : public Error {
 public:
  ClError(const std::string& what, int32_t code) : Error(what), code_(code) {}
  int32_t code() const { return code_; }  // a cl_int status, e.g. CL_OUT_OF_RESOURCES (-5)

 private:
  int32_t code_;
};

class GSS_API OutOfDeviceMemory : public Error {
 public:
  explicit OutOfDeviceMemory(const std::string& what) : Error(what) {}
};

// "CL_OUT_OF_RESOURCES" for -5, "CL_UNKNOWN_ERROR(-1234)" for codes the table does not know.
GSS_API std::string cl_error_name(int32_t code);

}  // namespace gss
