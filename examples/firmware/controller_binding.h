/*
 * controller_binding.h: names the generated controller that this program links, so that the
 * sources work with any controller name. The build defines (examples/firmware/CMakeLists.txt
 * from CONTROLLER_NAME):
 *   NMPC_CONTROLLER        the name, e.g. paper_quad    NMPC(step) -> paper_quad_step
 *   NMPC_CONTROLLER_UPPER  its macro prefix, PAPER_QUAD  NMPC_MACRO(N) -> PAPER_QUAD_N
 *   NMPC_CONTROLLER_HEADER its header, "paper_quad.h"
 */
#ifndef FIRMWARE_CONTROLLER_BINDING_H
#define FIRMWARE_CONTROLLER_BINDING_H

#if !defined(NMPC_CONTROLLER) || !defined(NMPC_CONTROLLER_UPPER) || \
    !defined(NMPC_CONTROLLER_HEADER)
#error "define NMPC_CONTROLLER, NMPC_CONTROLLER_UPPER and NMPC_CONTROLLER_HEADER (see above)"
#endif

#define NMPC_PASTE_(a, b) a##_##b
#define NMPC_PASTE(a, b) NMPC_PASTE_(a, b)
#define NMPC(symbol) NMPC_PASTE(NMPC_CONTROLLER, symbol)
#define NMPC_MACRO(symbol) NMPC_PASTE(NMPC_CONTROLLER_UPPER, symbol)
#define NMPC_STRING_(x) #x
#define NMPC_STRING(x) NMPC_STRING_(x)
#define NMPC_NAME NMPC_STRING(NMPC_CONTROLLER) /* "paper_quad" */

#include NMPC_CONTROLLER_HEADER

#endif /* FIRMWARE_CONTROLLER_BINDING_H */
