/* Test configuration of the C runtime: single precision (see c_runtime/qp/nmpc_rt.h). */
#ifndef NMPC_RT_CONFIG_H
#define NMPC_RT_CONFIG_H
#define NMPC_RT_PREFIX test_rtf_
#define NMPC_RT_SINGLE_PRECISION 1
#define NMPC_RT_QP_NMAX 40
#define NMPC_RT_QP_MMAX 60
#endif
