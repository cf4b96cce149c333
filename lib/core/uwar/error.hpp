// The error uwar-core raises for bad user input, in every domain.
#pragma once

#include <stdexcept>

namespace uwar {

// Raised by uwar-core for bad user input (names, files, values); what() names the problem.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace uwar
