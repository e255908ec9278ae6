# The closed-loop firmware of a generated float controller, for QEMU's mps2-an386 board
# (Cortex-M4F) with the toolchain file, or for the host without it (the same program, to
# compare trajectories):
#
#   attitude-nmpc generate CONFIG -o CTRL --precision float
#   cmake -S examples/firmware -B build \
#         -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake \
#         -DCONTROLLER_DIR=CTRL -DCONTROLLER_NAME=<name> -DFIRMWARE_SCENARIO=scenario.c
#   cmake --build build
#   qemu-system-arm -M mps2-an386 -icount shift=0 -nographic \
#         -semihosting-config enable=on,target=native -kernel build/nmpc_firmware.elf
#
# FIRMWARE_SCENARIO is the C table of set points and vehicle that
# attitude_nmpc.target.build.write_scenario_source writes (`attitude-nmpc target-report`
# does all of the above).
cmake_minimum_required(VERSION 3.13)
project(nmpc_firmware LANGUAGES C)

set(CONTROLLER_DIR "" CACHE PATH
    "directory of a generated controller (attitude-nmpc generate --precision float)")
set(CONTROLLER_NAME "" CACHE STRING "the controller's name, its C prefix")
set(FIRMWARE_SCENARIO "" CACHE FILEPATH
    "the scenario C file (attitude_nmpc.target.build.write_scenario_source)")
option(FIRMWARE_TRACE "print every step's status, time, torque and state" ON)

foreach(required CONTROLLER_DIR CONTROLLER_NAME FIRMWARE_SCENARIO)
    if("${${required}}" STREQUAL "")
        message(FATAL_ERROR "examples/firmware: set -D${required}=... (see CMakeLists.txt)")
    endif()
endforeach()
if(NOT EXISTS "${CONTROLLER_DIR}/CMakeLists.txt")
    message(FATAL_ERROR "examples/firmware: ${CONTROLLER_DIR} holds no generated controller "
                        "(no CMakeLists.txt)")
endif()
if(NOT EXISTS "${FIRMWARE_SCENARIO}")
    message(FATAL_ERROR "examples/firmware: the scenario file ${FIRMWARE_SCENARIO} does not exist")
endif()

add_subdirectory("${CONTROLLER_DIR}" controller)

add_executable(nmpc_firmware main.c plant.c text_output.c "${FIRMWARE_SCENARIO}")
string(TOUPPER "${CONTROLLER_NAME}" CONTROLLER_NAME_UPPER)
target_compile_definitions(nmpc_firmware PRIVATE
    NMPC_CONTROLLER=${CONTROLLER_NAME}
    NMPC_CONTROLLER_UPPER=${CONTROLLER_NAME_UPPER}
    NMPC_CONTROLLER_HEADER="${CONTROLLER_NAME}.h"
    FIRMWARE_TRACE=$<BOOL:${FIRMWARE_TRACE}>)
target_include_directories(nmpc_firmware PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(nmpc_firmware PROPERTIES
    C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(nmpc_firmware PRIVATE
    -Wall -Wextra -Wpedantic -Wdouble-promotion -Werror)
target_link_libraries(nmpc_firmware PRIVATE ${CONTROLLER_NAME} m)

if(CMAKE_SYSTEM_NAME STREQUAL "Generic" AND CMAKE_SYSTEM_PROCESSOR STREQUAL "arm")
    target_compile_definitions(nmpc_firmware PRIVATE FIRMWARE_REQUIRE_FLOAT=1)
    set(BOARD_DIR "${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386")
    target_sources(nmpc_firmware PRIVATE
        "${BOARD_DIR}/startup.c" "${BOARD_DIR}/semihosting.c" "${BOARD_DIR}/platform_mps2.c")
    target_include_directories(nmpc_firmware PRIVATE "${BOARD_DIR}")
    # Our own startup code (startup.c) instead of newlib's crt0; no syscalls are linked, so a
    # library function that needs one (malloc's _sbrk, stdio's _write) fails the link.
    target_link_options(nmpc_firmware PRIVATE
        -nostartfiles "-T${BOARD_DIR}/mps2_an386.ld"
        "-Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/nmpc_firmware.map")
    set_target_properties(nmpc_firmware PROPERTIES
        SUFFIX ".elf" LINK_DEPENDS "${BOARD_DIR}/mps2_an386.ld")
else()
    # On the host a double controller is allowed too (the yardstick of float's precision).
    target_compile_definitions(nmpc_firmware PRIVATE FIRMWARE_REQUIRE_FLOAT=0)
    target_sources(nmpc_firmware PRIVATE host/platform_host.c)
endif()
