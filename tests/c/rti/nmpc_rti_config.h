/* The names of the test controller "tc" for c_runtime/rti/ (see rti.h). */
#ifndef NMPC_RTI_CONFIG_H
#define NMPC_RTI_CONFIG_H
#define NMPC_API_PREFIX tc_
#define NMPC_CONFIG_PREFIX TC_
#include "tc_internal.h"
#include "tc_model_calls.h"
#endif
