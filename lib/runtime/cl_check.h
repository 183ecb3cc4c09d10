// Checking OpenCL calls: every call goes through GSS_CL_CHECK, which throws gss::ClError carrying the call
// text, the error's name (not a number) and where it happened.
#pragma once
#include <CL/cl.h>

#include <string>

#include "core/error.h"
#include "gsscale/export.h"

namespace gss {

class GSS_API ClError : public Error {
 public:
  ClError(const std::string& what, cl_int code) : Error(what), code_(code) {}
  cl_int code() const { return code_; }

 private:
  cl_int code_;
};

// "CL_OUT_OF_RESOURCES" for -5, "CL_UNKNOWN_ERROR(-1234)" for codes the table does not know.
GSS_API std::string cl_error_name(cl_int code);

[[noreturn]] GSS_API void throw_cl_error(cl_int code, const char* call, const char* file, int line);

}  // namespace gss

#define GSS_CL_CHECK(call)                                                      \
  do {                                                                          \
    const cl_int gss_cl_status_ = (call);                                       \
    if (gss_cl_status_ != CL_SUCCESS)                                           \
      ::gss::throw_cl_error(gss_cl_status_, #call, __FILE__, __LINE__);         \
  } while (0)
