# Compile-only check of the Crazyflie adapter: controller_nmpc.c with a generated float
# controller, as a static library (in a firmware, the file joins the out-of-tree controller
# sources instead). Built for the Cortex-M4F in CI:
#
#   attitude-nmpc generate examples/crazyflie.toml -o CTRL --precision float
#   cmake -S examples/firmware/crazyflie_adapter -B build \
#         -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake \
#         -DCONTROLLER_DIR=CTRL -DCONTROLLER_NAME=crazyflie
#   cmake --build build
cmake_minimum_required(VERSION 3.13)
project(nmpc_crazyflie_adapter LANGUAGES C)

set(CONTROLLER_DIR "" CACHE PATH "directory of a generated float controller")
set(CONTROLLER_NAME "" CACHE STRING "the controller's name, its C prefix")
foreach(required CONTROLLER_DIR CONTROLLER_NAME)
    if("${${required}}" STREQUAL "")
        message(FATAL_ERROR "crazyflie_adapter: set -D${required}=... (see CMakeLists.txt)")
    endif()
endforeach()

add_subdirectory("${CONTROLLER_DIR}" controller)

add_library(nmpc_crazyflie_adapter STATIC controller_nmpc.c)
string(TOUPPER "${CONTROLLER_NAME}" CONTROLLER_NAME_UPPER)
target_compile_definitions(nmpc_crazyflie_adapter PRIVATE
    NMPC_CONTROLLER=${CONTROLLER_NAME}
    NMPC_CONTROLLER_UPPER=${CONTROLLER_NAME_UPPER}
    NMPC_CONTROLLER_HEADER="${CONTROLLER_NAME}.h")
target_include_directories(nmpc_crazyflie_adapter PRIVATE
    "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/..")
set_target_properties(nmpc_crazyflie_adapter PROPERTIES
    C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(nmpc_crazyflie_adapter PRIVATE
    -Wall -Wextra -Wpedantic -Wdouble-promotion -Werror)
target_link_libraries(nmpc_crazyflie_adapter PUBLIC ${CONTROLLER_NAME})
