cmake_minimum_required(VERSION 3.18)
project(rodsim LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

find_package(Eigen3 3.3 NO_MODULE QUIET)
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR "rodsim needs Eigen 3: install the Debian package libeigen3-dev (apt-get install libeigen3-dev)")
endif()

set(PYBIND11_FINDPYTHON ON)
find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
if(NOT pybind11_DIR)
  # pip's pybind11 ships its CMake config inside the Python package.
  execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
                  OUTPUT_VARIABLE _pybind11_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(_pybind11_dir)
    set(pybind11_DIR "${_pybind11_dir}")
  endif()
endif()
find_package(pybind11 CONFIG REQUIRED)

file(GLOB_RECURSE RODSIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/rodsim/*.cpp)
pybind11_add_module(_rodsim ${RODSIM_SOURCES})
target_include_directories(_rodsim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp)
target_link_libraries(_rodsim PRIVATE Eigen3::Eigen)
install(TARGETS _rodsim LIBRARY DESTINATION gwtool)
