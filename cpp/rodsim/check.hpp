// Input checks shared by the core: a failed check throws std::invalid_argument, which pybind11
// turns into Python's ValueError. Messages start with the field name as the Python API spells it.
#pragma once
#include <stdexcept>
#include <string>

namespace rodsim {

inline void check_field(bool ok, const std::string& msg) {
  if (!ok) throw std::invalid_argument(msg);
}

}  // namespace rodsim
