# CMake toolchain file: bare-metal Cortex-M4F (ARMv7E-M with the single-precision FPU),
# GNU Arm Embedded toolchain (Debian: gcc-arm-none-eabi, libnewlib-arm-none-eabi).
#
#   cmake -S <generated controller> -B build \
#         -DCMAKE_TOOLCHAIN_FILE=<repo>/cmake/arm-none-eabi-cortex-m4f.cmake
#
# builds a generated controller (--precision float) unchanged, as a static library for the
# hard-float ABI: float arithmetic runs on the FPU (fpv4-sp-d16), double arithmetic would
# call the soft-float routines __aeabi_d*, which `attitude-nmpc target-report` checks are
# absent. Executables link against newlib-nano when it is installed (--specs=nano.specs)
# and bring their own startup code and linker script (examples/firmware/).
#
# The CPU flags are CMAKE_C_FLAGS_INIT: CMake adds the CFLAGS environment variable to them,
# but -DCMAKE_C_FLAGS=... on the command line replaces them; put extra flags in CFLAGS or
# CMAKE_C_FLAGS_<CONFIG> instead. ARM_TOOLCHAIN_PREFIX (cache) selects another toolchain,
# e.g. /opt/gcc-arm/bin/arm-none-eabi-.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(ARM_TOOLCHAIN_PREFIX "arm-none-eabi-" CACHE STRING
    "Prefix of the cross tools (arm-none-eabi-gcc, ...), with its directory if not on PATH")
set(CMAKE_C_COMPILER "${ARM_TOOLCHAIN_PREFIX}gcc")
set(CMAKE_ASM_COMPILER "${ARM_TOOLCHAIN_PREFIX}gcc")
set(CMAKE_AR "${ARM_TOOLCHAIN_PREFIX}ar" CACHE FILEPATH "archiver")
set(CMAKE_RANLIB "${ARM_TOOLCHAIN_PREFIX}ranlib" CACHE FILEPATH "ranlib")
set(CMAKE_OBJCOPY "${ARM_TOOLCHAIN_PREFIX}objcopy" CACHE FILEPATH "objcopy")
set(CMAKE_SIZE "${ARM_TOOLCHAIN_PREFIX}size" CACHE FILEPATH "size")

# Bare metal: CMake's compiler check must not link an executable (there is no startup code
# or linker script at that point).
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(CORTEX_M4F_FLAGS "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
# -ffunction-sections/-fdata-sections let the linker drop what a firmware does not call.
set(CMAKE_C_FLAGS_INIT "${CORTEX_M4F_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_ASM_FLAGS_INIT "${CORTEX_M4F_FLAGS}")

# newlib-nano if this toolchain has it for the FPU multilib (thumb/v7e-m+fp/hard).
separate_arguments(_cortex_m4f_flag_list UNIX_COMMAND "${CORTEX_M4F_FLAGS}")
execute_process(COMMAND "${CMAKE_C_COMPILER}" ${_cortex_m4f_flag_list}
                        -print-file-name=libc_nano.a
                OUTPUT_VARIABLE _cortex_m4f_nano OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
if(IS_ABSOLUTE "${_cortex_m4f_nano}" AND EXISTS "${_cortex_m4f_nano}")
    set(CMAKE_EXE_LINKER_FLAGS_INIT "--specs=nano.specs -Wl,--gc-sections")
else()
    set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,--gc-sections")
endif()

# Look for libraries and headers in the cross environment only, programs on the host.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
