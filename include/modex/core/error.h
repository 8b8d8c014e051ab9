// The one error type of the core: a message that names what was wrong.
#pragma once
#include <stdexcept>
#include <string>

namespace modex {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace modex
