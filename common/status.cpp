#include "common/status.h"

#include <cerrno>
#include <cstring>

namespace camrig {

std::string_view ErrcName(Errc code) {
  switch (code) {
    case Errc::kInvalidArgument:
      return "invalid argument";
    case Errc::kNotFound:
      return "not found";
    case Errc::kIo:
      return "I/O error";
    case Errc::kWrongState:
      return "wrong state";
    case Errc::kUnavailable:
      return "unavailable";
    case Errc::kParse:
      return "parse error";
    case Errc::kTimeout:
      return "timeout";
    case Errc::kInternal:
      return "internal error";
    case Errc::kAlreadyExists:
      return "already exists";
  }
  return "unknown";
}

Error SystemError(std::string_view what, int errnum) {
  std::string message(what);
  message += ": ";
  message += std::strerror(errnum);
  const Errc code = errnum == ENOENT ? Errc::kNotFound : errnum == EEXIST ? Errc::kAlreadyExists : Errc::kIo;
  return Error(code, std::move(message));
}

}  // namespace camrig
