# CTest suite of the C runtime (c_runtime/qp/): the QP/QCQP unit tests, built in double and in
# single precision with the project's warning flags.
#   cmake -S tests/c/runtime -B /tmp/x && cmake --build /tmp/x && ctest --test-dir /tmp/x
cmake_minimum_required(VERSION 3.16)
project(nmpc_rt_tests C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(RUNTIME_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../../../c_runtime/qp)
set(RUNTIME_SOURCES ${RUNTIME_DIR}/linalg.c ${RUNTIME_DIR}/qp.c ${RUNTIME_DIR}/qcqp.c)

enable_testing()
foreach(precision double float)
  add_executable(test_qp_${precision} test_qp.c ${RUNTIME_SOURCES})
  target_include_directories(test_qp_${precision} PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/config_${precision} ${CMAKE_CURRENT_SOURCE_DIR}/.. ${RUNTIME_DIR})
  target_compile_options(test_qp_${precision} PRIVATE
    -Wall -Wextra -Wpedantic -Wdouble-promotion -Werror)
  target_link_libraries(test_qp_${precision} PRIVATE m)
  add_test(NAME qp_${precision} COMMAND test_qp_${precision})
endforeach()
