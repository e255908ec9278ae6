/* Test configuration of the C runtime: double precision (see c_runtime/qp/nmpc_rt.h). */
#ifndef NMPC_RT_CONFIG_H
#define NMPC_RT_CONFIG_H
#define NMPC_RT_PREFIX test_rt_
#define NMPC_RT_SINGLE_PRECISION 0
#define NMPC_RT_QP_NMAX 40
#define NMPC_RT_QP_MMAX 60
#endif
