# The adapter's cost per stabilizer tick on the Cortex-M4F, in QEMU (README.md, "Timing"):
# main.c with controller_nmpc.c against the stubs (NMPC_CF_STUBS) and a generated float
# controller, on examples/firmware's mps2-an386 board support, the plant lagging the torque as
# the configuration's [actuator] table says (examples/firmware/plant.c):
#
#   attitude-nmpc generate examples/crazyflie.toml -o CTRL --precision float --name crazyflie
#   python -c "from attitude_nmpc import target_build, config; target_build.write_scenario_source(
#              config.load_config('examples/crazyflie.toml'), 'scenario.c')"
#   cmake -S examples/crazyflie_app/qemu -B build \
#         -DCMAKE_TOOLCHAIN_FILE=$PWD/cmake/arm-none-eabi-cortex-m4f.cmake \
#         -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_FLAGS_RELEASE=-Os \
#         -DCONTROLLER_DIR=CTRL -DCONTROLLER_NAME=crazyflie -DFIRMWARE_SCENARIO=$PWD/scenario.c
#   cmake --build build
#   qemu-system-arm -M mps2-an386 -icount shift=0 -nographic \
#         -semihosting-config enable=on,target=native -kernel build/crazyflie_app_timing.elf
cmake_minimum_required(VERSION 3.13)
project(crazyflie_app_timing LANGUAGES C)

set(CONTROLLER_DIR "" CACHE PATH "directory of a generated float controller")
set(CONTROLLER_NAME "" CACHE STRING "the controller's name, its C prefix")
set(FIRMWARE_SCENARIO "" CACHE FILEPATH
    "the scenario C file (attitude_nmpc.target.build.write_scenario_source)")
foreach(required CONTROLLER_DIR CONTROLLER_NAME FIRMWARE_SCENARIO)
    if("${${required}}" STREQUAL "")
        message(FATAL_ERROR "crazyflie_app/qemu: set -D${required}=... (see CMakeLists.txt)")
    endif()
endforeach()
if(NOT (CMAKE_SYSTEM_NAME STREQUAL "Generic" AND CMAKE_SYSTEM_PROCESSOR STREQUAL "arm"))
    message(FATAL_ERROR "crazyflie_app/qemu: configure with cmake/arm-none-eabi-cortex-m4f.cmake")
endif()

set(APP_DIR "${CMAKE_CURRENT_SOURCE_DIR}/..")
set(FIRMWARE_DIR "${APP_DIR}/../firmware")
set(BOARD_DIR "${FIRMWARE_DIR}/mps2_an386")
add_subdirectory("${CONTROLLER_DIR}" controller)

add_executable(crazyflie_app_timing main.c
    "${APP_DIR}/src/controller_nmpc.c" "${APP_DIR}/stubs/firmware_environment.c"
    "${FIRMWARE_DIR}/plant.c" "${FIRMWARE_DIR}/text_output.c" "${FIRMWARE_SCENARIO}"
    "${BOARD_DIR}/startup.c" "${BOARD_DIR}/semihosting.c" "${BOARD_DIR}/platform_mps2.c")
string(TOUPPER "${CONTROLLER_NAME}" CONTROLLER_NAME_UPPER)
target_compile_definitions(crazyflie_app_timing PRIVATE NMPC_CF_STUBS
    NMPC_CONTROLLER=${CONTROLLER_NAME}
    NMPC_CONTROLLER_UPPER=${CONTROLLER_NAME_UPPER}
    NMPC_CONTROLLER_HEADER="${CONTROLLER_NAME}.h")
# As src/Kbuild: the generated header says whether the controller has a [disturbance] or an
# [actuator] table.
file(READ "${CONTROLLER_DIR}/${CONTROLLER_NAME}_config.h" CONTROLLER_CONFIG_H)
foreach(table DISTURBANCE_MAX:NMPC_CF_DISTURBANCE LAG_FACTOR:NMPC_CF_LAG)
    string(REPLACE ":" ";" table "${table}")
    list(GET table 0 macro)
    list(GET table 1 flag)
    string(FIND "${CONTROLLER_CONFIG_H}" "_${macro} " found)
    if(NOT found EQUAL -1)
        target_compile_definitions(crazyflie_app_timing PRIVATE ${flag}=1)
    endif()
endforeach()
target_include_directories(crazyflie_app_timing PRIVATE
    "${APP_DIR}/stubs" "${FIRMWARE_DIR}" "${BOARD_DIR}")
# The adapter is C11 like the firmware (gnu11); the generated controller keeps its C99.
set_target_properties(crazyflie_app_timing PROPERTIES
    C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF SUFFIX ".elf"
    LINK_DEPENDS "${BOARD_DIR}/mps2_an386.ld")
target_compile_options(crazyflie_app_timing PRIVATE
    -Wall -Wextra -Wpedantic -Wdouble-promotion -Werror)
target_link_libraries(crazyflie_app_timing PRIVATE ${CONTROLLER_NAME} m)
target_link_options(crazyflie_app_timing PRIVATE -nostartfiles "-T${BOARD_DIR}/mps2_an386.ld")
