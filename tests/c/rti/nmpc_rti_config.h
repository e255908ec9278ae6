/* The names of the test controller "tc" for c_runtime/rti/ (see rti.h). */
#ifndef NMPC_RTI_CONFIG_H
#define NMPC_RTI_CONFIG_H
#define NMPC_API_PREFIX tc_
#define NMPC_CONFIG_PREFIX TC_
#ifdef TC_DISTURBANCE /* the build's variant with the disturbance observer */
#define NMPC_RTI_DISTURBANCE 1
#endif
#include "tc_internal.h"
#include "tc_model_calls.h"
#endif
