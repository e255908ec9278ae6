/*
 * nmpc_rt.h: common header of the attitude-nmpc C runtime (dense QP and QCQP solver, small
 * linear algebra). The runtime is copied verbatim into every generated controller.
 *
 * Contract of "nmpc_rt_config.h" (written by the code generator for each controller, and by
 * the runtime's own tests; it is not part of c_runtime/):
 *
 *   NMPC_RT_PREFIX            required. An identifier prefix, e.g. `paper_quad_rt_`. Every
 *                             external symbol of the runtime is NMPC_RT(name), i.e. the
 *                             prefix pasted before `name`, so that two controllers (two
 *                             copies of the runtime with different prefixes) link into one
 *                             program.
 *   NMPC_RT_SINGLE_PRECISION  required, 0 or 1. 1: nmpc_rt_real is float and all maths is
 *                             single precision (sqrtf, fabsf, FLT_EPSILON); 0: double.
 *   NMPC_RT_QP_NMAX           required, >= 1. Largest number of QP variables n. Sizes the
 *                             workspace arrays (no dynamic memory).
 *   NMPC_RT_QP_MMAX           required, >= 1. Largest number of general rows m of the QP.
 *   NMPC_RT_QCQP_PMAX         optional (default 6). Largest number of rows of the factor Lq
 *                             of the QCQP's quadratic constraint.
 *
 * The config header must contain nothing else that the runtime relies on. A translation unit
 * includes the runtime headers of one controller only (they are internal to it: the
 * controller's public header must not include them).
 *
 * Infinite bounds: any bound with |value| >= NMPC_RT_QP_INF (1e20), +-INFINITY included, is
 * absent.
 */
#ifndef NMPC_RT_H
#define NMPC_RT_H

#include "nmpc_rt_config.h"

#include <float.h>
#include <math.h>

#if !defined(NMPC_RT_PREFIX)
#error "nmpc_rt_config.h must define NMPC_RT_PREFIX"
#endif
#if !defined(NMPC_RT_SINGLE_PRECISION)
#error "nmpc_rt_config.h must define NMPC_RT_SINGLE_PRECISION (0 or 1)"
#endif
#if !defined(NMPC_RT_QP_NMAX) || !defined(NMPC_RT_QP_MMAX)
#error "nmpc_rt_config.h must define NMPC_RT_QP_NMAX and NMPC_RT_QP_MMAX"
#endif
#if NMPC_RT_QP_NMAX < 1 || NMPC_RT_QP_MMAX < 1
#error "NMPC_RT_QP_NMAX and NMPC_RT_QP_MMAX must be >= 1"
#endif
#if !defined(NMPC_RT_QCQP_PMAX)
#define NMPC_RT_QCQP_PMAX 6
#endif

/* Symbol prefixing: NMPC_RT(qp_solve) -> <prefix>qp_solve. */
#define NMPC_RT_CONCAT2(a, b) a##b
#define NMPC_RT_CONCAT(a, b) NMPC_RT_CONCAT2(a, b)
#define NMPC_RT(name) NMPC_RT_CONCAT(NMPC_RT_PREFIX, name)

#if NMPC_RT_SINGLE_PRECISION
typedef float nmpc_rt_real;
#define NMPC_RT_SQRT(x) sqrtf(x)
#define NMPC_RT_FABS(x) fabsf(x)
#define NMPC_RT_MACHINE_EPS FLT_EPSILON
#define NMPC_RT_SMALLEST_NORMAL FLT_MIN
#define NMPC_RT_LARGEST FLT_MAX
#define NMPC_RT_LITERAL(x) x##f
#else
typedef double nmpc_rt_real;
#define NMPC_RT_SQRT(x) sqrt(x)
#define NMPC_RT_FABS(x) fabs(x)
#define NMPC_RT_MACHINE_EPS DBL_EPSILON
#define NMPC_RT_SMALLEST_NORMAL DBL_MIN
#define NMPC_RT_LARGEST DBL_MAX
#define NMPC_RT_LITERAL(x) x
#endif

/* A helper marked NOINLINE keeps its frame out of its caller's (gcc inlines the static
   functions called once, and their frames then add up in the caller's): a smaller
   worst-case stack over the call tree. No effect with other compilers. */
#if defined(__GNUC__)
#define NMPC_RT_NOINLINE __attribute__((noinline))
#else
#define NMPC_RT_NOINLINE
#endif

/* A bound with |value| >= NMPC_RT_QP_INF is absent (so are +-INFINITY). */
#define NMPC_RT_QP_INF NMPC_RT_LITERAL(1e20)

/*
 * Tolerances of the QP solver (see qp.h for where each is used), all relative and derived
 * from the machine epsilon, so that the same code is right in float and in double:
 *   FEAS: a constraint is violated when its violation exceeds FEAS times its scale
 *         1 + |bound| + ||row||_1 ||z||_inf (the rounding error of row'z is below that).
 *   DEP:  a constraint is linearly dependent on the active ones when the part of its
 *         normal outside their span, in the H^-1 metric, is below DEP times its H^-1 norm;
 *         a dual step coefficient r_j counts as positive only above the same relative size.
 *   PD:   H is not positive definite when a Cholesky pivot is below PD times the diagonal.
 */
#define NMPC_RT_QP_FEAS_TOL (NMPC_RT_LITERAL(256.0) * NMPC_RT_MACHINE_EPS)
#define NMPC_RT_QP_DEP_TOL (NMPC_RT_LITERAL(1024.0) * NMPC_RT_MACHINE_EPS)
#define NMPC_RT_QP_PD_TOL (NMPC_RT_LITERAL(16.0) * NMPC_RT_MACHINE_EPS)

#endif /* NMPC_RT_H */
