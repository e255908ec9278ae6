/*
 * nlp_callbacks.c: the NLP of ocp.py handed to Ipopt. Its bounds, the sparsity of its
 * constraint Jacobian and of the lower triangle of the Hessian of its Lagrangian, Ipopt's
 * options (<name>_data.c, <name>_internal.h), and the callbacks that evaluate it with CasADi's functions
 * (<name>_nlp.c). Ipopt's user_data is the workspace.
 */
#include "nmpc_ipopt.h"

static workspace *of(UserDataPtr user)
{
    return (workspace *)user;
}

static ip_bool eval_f(ip_index n, ip_number *w, ip_bool new_w, ip_number *f, UserDataPtr user)
{
    workspace *ws = of(user);
    (void)n;
    (void)new_w;
    return NMPC_CALL(nlp_f)(&ws->casadi, w, ws->p, f);
}

static ip_bool eval_grad_f(ip_index n, ip_number *w, ip_bool new_w, ip_number *grad,
                           UserDataPtr user)
{
    workspace *ws = of(user);
    (void)n;
    (void)new_w;
    return NMPC_CALL(nlp_grad_f)(&ws->casadi, w, ws->p, grad);
}

static ip_bool eval_g(ip_index n, ip_number *w, ip_bool new_w, ip_index m, ip_number *g,
                      UserDataPtr user)
{
    workspace *ws = of(user);
    (void)n;
    (void)new_w;
    (void)m;
    return NMPC_CALL(nlp_g)(&ws->casadi, w, ws->p, g);
}

/* Ipopt asks for the structure (values NULL) once, then for the values in that order. */
static void structure(const int *rows, const int *cols, int nnz, ip_index *row,
                      ip_index *col)
{
    int k;
    for (k = 0; k < nnz; ++k) {
        row[k] = rows[k];
        col[k] = cols[k];
    }
}

static ip_bool eval_jac_g(ip_index n, ip_number *w, ip_bool new_w, ip_index m,
                          ip_index nele_jac, ip_index *row, ip_index *col, ip_number *values,
                          UserDataPtr user)
{
    workspace *ws = of(user);
    (void)n;
    (void)new_w;
    (void)m;
    if (values == 0) {
        /* In the order of CasADi's (column-major) nonzeros, C indexing. */
        structure(DATA.jacobian_row, DATA.jacobian_col, nele_jac, row, col);
        return 1;
    }
    return NMPC_CALL(nlp_jac_g)(&ws->casadi, w, ws->p, values);
}

/* The steps of eval_jac_g on the Hessian: both signatures are Ipopt's (hence the unused
   parameters of each), their common part is structure(). */
static ip_bool eval_h(ip_index n, ip_number *w, ip_bool new_w, ip_number obj_factor,
                      ip_index m, ip_number *lambda, ip_bool new_lambda, ip_index nele_hess,
                      ip_index *row, ip_index *col, ip_number *values, UserDataPtr user)
{
    workspace *ws = of(user);
    (void)n;
    (void)new_w;
    (void)m;
    (void)new_lambda;
    if (values == 0) {
        structure(DATA.hessian_row, DATA.hessian_col, nele_hess, row, col);
        return 1;
    }
    return NMPC_CALL(nlp_hess_lagrangian)(&ws->casadi, w, ws->p, &obj_factor, lambda, values);
}

/* Called once per Ipopt iteration: counts them. */
static ip_bool intermediate(ip_index alg_mod, ip_index iter_count, ip_number obj_value,
                            ip_number inf_pr, ip_number inf_du, ip_number mu, ip_number d_norm,
                            ip_number regularization_size, ip_number alpha_du,
                            ip_number alpha_pr, ip_index ls_trials, UserDataPtr user)
{
    (void)alg_mod;
    (void)obj_value;
    (void)inf_pr;
    (void)inf_du;
    (void)mu;
    (void)d_norm;
    (void)regularization_size;
    (void)alpha_du;
    (void)alpha_pr;
    (void)ls_trials;
    of(user)->iterations = iter_count;
    return 1;
}

IpoptProblem NMPC_API(nlp_create)(void)
{
    real x_l[NW], x_u[NW], g_l[NG], g_u[NG];
    IpoptProblem problem;
    int ok = 1;
    /* Ipopt reads bounds at or beyond +-1e19 as none (the data holds +-1e20). Copied: 3.11
       takes them non-const. */
    copy(x_l, DATA.lower_w, NW);
    copy(x_u, DATA.upper_w, NW);
    copy(g_l, DATA.lower_g, NG);
    copy(g_u, DATA.upper_g, NG);
    problem = CreateIpoptProblem(NW, x_l, x_u, NG, g_l, g_u, NMPC_CONFIG(JAC_NNZ),
                                 NMPC_CONFIG(HESS_NNZ), 0, eval_f, eval_g, eval_grad_f,
                                 eval_jac_g, eval_h);
    if (problem == 0) {
        return 0;
    }
    /* python_ipopt.ipopt_options, one Add*Option call per option. */
#define STRING_OPTION(key, value) ok = ok && AddIpoptStrOption(problem, key, value);
#define INT_OPTION(key, value) ok = ok && AddIpoptIntOption(problem, key, value);
#define NUMBER_OPTION(key, value) ok = ok && AddIpoptNumOption(problem, key, value);
    NMPC_CONFIG(IPOPT_OPTIONS)(STRING_OPTION, INT_OPTION, NUMBER_OPTION)
#undef STRING_OPTION
#undef INT_OPTION
#undef NUMBER_OPTION
    ok = ok && SetIntermediateCallback(problem, intermediate);
    if (!ok) {
        FreeIpoptProblem(problem);
        return 0;
    }
    return problem;
}
