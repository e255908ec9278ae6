/* The QP runtime's configuration for the test controller "tc" (see nmpc_rt.h). */
#ifndef NMPC_RT_CONFIG_H
#define NMPC_RT_CONFIG_H
#define NMPC_RT_PREFIX tc_rt_
#define NMPC_RT_SINGLE_PRECISION TC_SINGLE_PRECISION
#define NMPC_RT_QP_NMAX 7
#define NMPC_RT_QP_MMAX 16
#define NMPC_RT_QCQP_PMAX 6
#endif
