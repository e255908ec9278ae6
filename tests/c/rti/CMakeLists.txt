# CTest suite of the controller's C (c_runtime/rti/, with the QP runtime of c_runtime/qp/),
# without Python: the hand-written test controller "tc" on its test model, in double and in
# single precision, once with no QP iterations (the ladder's last rung) and once with the
# disturbance observer (TC_DISTURBANCE), with the project's warning flags.
#   cmake -S tests/c/rti -B /tmp/x && cmake --build /tmp/x && ctest --test-dir /tmp/x
cmake_minimum_required(VERSION 3.16)
project(nmpc_rti_tests C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(C_RUNTIME ${CMAKE_CURRENT_SOURCE_DIR}/../../../c_runtime)
file(GLOB CONTROLLER_SOURCES ${C_RUNTIME}/qp/*.c ${C_RUNTIME}/rti/*.c)
set(OBSERVER_SOURCES ${C_RUNTIME}/rti_disturbance/observer.c)

enable_testing()
foreach(precision double float)
  foreach(variant full no_qp_iterations disturbance)
    set(target test_rti_${precision}_${variant})
    add_executable(${target} test_rti.c tc_data.c ${CONTROLLER_SOURCES}
      $<$<STREQUAL:${variant},disturbance>:${OBSERVER_SOURCES}>)
    target_include_directories(${target} PRIVATE
      ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/.. ${C_RUNTIME}/common
      ${C_RUNTIME}/qp ${C_RUNTIME}/rti)
    target_compile_definitions(${target} PRIVATE
      TC_SINGLE_PRECISION=$<IF:$<STREQUAL:${precision},float>,1,0>
      $<$<STREQUAL:${variant},no_qp_iterations>:TC_QP_MAX_ITERATIONS=0>
      $<$<STREQUAL:${variant},disturbance>:TC_DISTURBANCE>)
    target_compile_options(${target} PRIVATE
      -Wall -Wextra -Wpedantic -Wdouble-promotion -Werror)
    target_link_libraries(${target} PRIVATE m)
    add_test(NAME rti_${precision}_${variant} COMMAND ${target})
  endforeach()
endforeach()
