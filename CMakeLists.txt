# attitude-nmpc's hand-written C, for a C developer's first look without Python:
#   cmake -S . -B build && cmake --build build && ctest --test-dir build
# builds and runs the unit tests of the QP runtime (c_runtime/qp/, tests/c/runtime/) and of
# the controller (c_runtime/rti/ on a hand-written test controller, tests/c/rti/), in double
# and in float.
# With -DCONTROLLER_DIR=<a folder written by `attitude-nmpc generate`>, that controller's
# static library is built too (target <name>, as in a firmware's add_subdirectory).
cmake_minimum_required(VERSION 3.16)
project(attitude_nmpc C)

enable_testing()
add_subdirectory(tests/c/runtime)
add_subdirectory(tests/c/rti)

set(CONTROLLER_DIR "" CACHE PATH "a generated controller to build as well (optional)")
if(CONTROLLER_DIR)
  if(NOT EXISTS "${CONTROLLER_DIR}/CMakeLists.txt")
    message(FATAL_ERROR "CONTROLLER_DIR=${CONTROLLER_DIR} has no CMakeLists.txt: "
                        "write one with `attitude-nmpc generate CONFIG -o DIR`")
  endif()
  add_subdirectory("${CONTROLLER_DIR}" controller)
endif()
