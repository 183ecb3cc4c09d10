// Errors thrown by gsscale. Every exception the library throws derives from gss::Error, so callers can
// catch one type; the message names the file, shape or value that is wrong.
#pragma once
#include <stdexcept>
#include <string>

#include "gsscale/export.h"

namespace gss {

class GSS_API Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Malformed user input (a file, a flag, a value): the message names the source and the problem.
class GSS_API InputError : public Error {
 public:
  explicit InputError(const std::string& what) : Error(what) {}
};

}  // namespace gss
