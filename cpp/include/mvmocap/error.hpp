#pragma once
// Errors raised by mvmocap. Precondition failures derive from std::invalid_argument (ValueError in
// Python), file and I/O failures from std::runtime_error via IoError (OSError in Python).
#include <stdexcept>
#include <string>

namespace mvmocap {

/// A file could not be read or written, or its contents are not what mvmocap expects.
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace mvmocap
