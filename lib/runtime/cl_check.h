// Checking OpenCL calls: every call goes through GSS_CL_CHECK, which throws gss::ClError carrying the call
// text, the error's name (not a number) and where it happened.
#pragma once
#include <CL/cl.h>

#include "gsscale/errors.h"

namespace gss {

[[noreturn]] void throw_cl_error(cl_int code, const char* call, const char* file, int line);

}  // namespace gss

#define GSS_CL_CHECK(call)                                                      \
  do {                                                                          \
    const cl_int gss_cl_status_ = (call);                                       \
    if (gss_cl_status_ != CL_SUCCESS)                                           \
      ::gss::throw_cl_error(gss_cl_status_, #call, __FILE__, __LINE__);         \
  } while (0)
