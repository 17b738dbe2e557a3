/* riemann.h -- the exact Riemann solver of the 1-D Euler equations for an ideal gas
 * (Toro, "Riemann Solvers and Numerical Methods for Fluid Dynamics", ch. 4), for the
 * pair problems of Godunov SPH (gsph.h): the star pressure p* is the root of
 *
 *   f(p) = f_L(p) + f_R(p) + (u_R - u_L) = 0                                  (4.5)
 *
 * (f_K a shock branch above p_K, a rarefaction branch below), found by Newton from
 * Toro's adaptive guess inside a bracket that shrinks on every step, and
 * u* = (u_L + u_R)/2 + (f_R(p*) - f_L(p*))/2 (4.9).  The same physics as sph/riemann.py,
 * which stays the independent reference: tests/test_gsph.py compares the two.
 * Beside it, for -DGSPH_ANRS, Toro's adaptive non-iterative solver (riemann_adaptive,
 * his section 9.5.2): no Newton steps, an approximate p* and u* (tests/test_riemann_approx.py).
 *
 * Every expression is symmetric under the mirror (L, u) <-> (R, -u), so a pair solved
 * from either particle gets the same p* and the opposite u*, bit for bit.
 */
#ifndef RIEMANN_H
#define RIEMANN_H

#include <math.h>

#include "sph.h" /* MIN, MAX */

/* Newton stops after a step that changed p by less than this fraction: Newton being
 * quadratic, what is left of the error is then of the order of its square, 1e-12 of
 * p* (the tests compare with sph.riemann to 1e-10); one or two steps from Toro's guess
 * where the two states are alike, as in most pairs.  MAX_ITER only bounds a
 * pathological case: the bracket halves at least every other step, so 200 steps reach
 * any double. */
#define RIEMANN_TOLERANCE 1e-6
#define RIEMANN_MAX_ITER 200

/* The powers of gamma that the solver needs, computed once per force pass. */
struct riemann_gas {
    double gamma;
    double z;         /* (gamma - 1) / (2 gamma) */
    double shock_a;   /* 2 / (gamma + 1): A_K = shock_a / rho_K (4.8) */
    double shock_b;   /* (gamma - 1) / (gamma + 1): B_K = shock_b p_K */
    double fan;       /* 2 / (gamma - 1) */
};

static inline struct riemann_gas riemann_gas(double gamma)
{
    struct riemann_gas g = {gamma, (gamma - 1.0) / (2.0 * gamma), 2.0 / (gamma + 1.0),
                            (gamma - 1.0) / (gamma + 1.0), 2.0 / (gamma - 1.0)};
    return g;
}

/* f_K(p) and df_K/dp for the state (rho, p_k, c) of one side (4.6, 4.7, 4.37). */
static inline double riemann_side(double p, double rho, double p_k, double c,
                                  const struct riemann_gas *g, double *slope)
{
    if (p > p_k) { /* shock */
        double b = g->shock_b * p_k, q = sqrt(g->shock_a / (rho * (p + b)));
        *slope = q * (1.0 - 0.5 * (p - p_k) / (b + p));
        return (p - p_k) * q;
    }
    double ratio = p / p_k, power = pow(ratio, g->z); /* rarefaction */
    *slope = power / (ratio * rho * c);
    return g->fan * c * (power - 1.0);
}

/* The primitive-variable (PVRS) estimate of p*, the linearised solution (4.47). */
static inline double pvrs_pressure(double rho_l, double u_l, double p_l, double c_l,
                                   double rho_r, double u_r, double p_r, double c_r)
{
    return 0.5 * (p_l + p_r) - 0.125 * (u_r - u_l) * (rho_l + rho_r) * (c_l + c_r);
}

/* The two-rarefaction estimate (4.46) as p*^z; *pz_l, *pz_r get p_L^z, p_R^z. */
static inline double trrs_power(double u_l, double p_l, double c_l, double u_r, double p_r,
                                double c_r, const struct riemann_gas *g, double *pz_l,
                                double *pz_r)
{
    double num = c_l + c_r - 0.5 * (g->gamma - 1.0) * (u_r - u_l);
    *pz_l = pow(p_l, g->z);
    *pz_r = pow(p_r, g->z);
    return num / (c_l / *pz_l + c_r / *pz_r);
}

/* g_K(p_hat) of the two-shock estimate (4.48): f_K(p) ~ (p - p_K) g_K(p_hat). */
static inline double tsrs_weight(double p_hat, double rho, double p_k,
                                 const struct riemann_gas *g)
{
    return sqrt(g->shock_a / (rho * (p_hat + g->shock_b * p_k)));
}

/* Toro's adaptive starting pressure: PVRS (4.47) for a mild jump, the two-rarefaction
 * (4.46) or the two-shock (4.48) estimate otherwise.  (Toro takes PVRS only when it
 * lies between p_L and p_R; as a start of Newton it serves for any mild jump, which
 * spares most separating pairs the three powers of the two-rarefaction estimate.) */
static inline double riemann_guess(double rho_l, double u_l, double p_l, double c_l,
                                   double rho_r, double u_r, double p_r, double c_r,
                                   const struct riemann_gas *g)
{
    double p_min = MIN(p_l, p_r), p_max = MAX(p_l, p_r);
    double p_pv = pvrs_pressure(rho_l, u_l, p_l, c_l, rho_r, u_r, p_r, c_r);
    if (p_max < 2.0 * p_min && p_pv > 0.0)
        return p_pv;
    if (p_pv < p_min) {
        double pz_l, pz_r;
        return pow(trrs_power(u_l, p_l, c_l, u_r, p_r, c_r, g, &pz_l, &pz_r), 1.0 / g->z);
    }
    double p_hat = MAX(0.0, p_pv);
    double g_l = tsrs_weight(p_hat, rho_l, p_l, g), g_r = tsrs_weight(p_hat, rho_r, p_r, g);
    return (g_l * p_l + g_r * p_r - (u_r - u_l)) / (g_l + g_r);
}

/* The vacuum test of every pair solver (Toro 4.40): states this far apart do not
 * push, and u* (multiplied by p* = 0 wherever it is used) is the mean velocity. */
static inline int riemann_vacuum(double u_l, double c_l, double u_r, double c_r,
                                 const struct riemann_gas *g, double *p_star, double *u_star)
{
    if (u_r - u_l < g->fan * (c_l + c_r))
        return 0;
    *p_star = 0.0;
    *u_star = 0.5 * (u_l + u_r);
    return 1;
}

/* p* and u* of the Riemann problem (rho, u, p, c)_L | (rho, u, p, c)_R, all rho, p > 0.
 * States that would open a vacuum between them (u_R - u_L >= 2 (c_L + c_R)/(gamma - 1),
 * Toro 4.40) have p* = 0 (riemann_vacuum). */
static inline void riemann_star(double rho_l, double u_l, double p_l, double c_l,
                                double rho_r, double u_r, double p_r, double c_r,
                                const struct riemann_gas *g, double *p_star, double *u_star)
{
    if (riemann_vacuum(u_l, c_l, u_r, c_r, g, p_star, u_star))
        return;
    double du = u_r - u_l;
    double p = riemann_guess(rho_l, u_l, p_l, c_l, rho_r, u_r, p_r, c_r, g);
    if (!(p > 0.0))
        p = 1e-8 * MIN(p_l, p_r);
    /* f is increasing and concave with f(0) < 0: Newton inside a shrinking bracket.
     * The last step is not evaluated again: f_L, f_R at its end are their values at its
     * start moved along their slopes, exact to the square of that step. */
    double lo = 0.0, hi = INFINITY, f_l = 0.0, f_r = 0.0, d_l = 0.0, d_r = 0.0, step = 0.0;
    for (int iter = 0; iter < RIEMANN_MAX_ITER; iter++) {
        f_l = riemann_side(p, rho_l, p_l, c_l, g, &d_l);
        f_r = riemann_side(p, rho_r, p_r, c_r, g, &d_r);
        double f = f_l + f_r + du;
        step = 0.0;
        if (f == 0.0)
            break;
        if (f < 0.0)
            lo = p;
        else
            hi = p;
        double next = p - f / (d_l + d_r);
        /* A step below half an ulp: p is converged.  Two states a round-off apart (the
         * ambient gas ahead of a blast: half the pairs at Sedov 32^3) have f at the
         * guess of the size of round-off; the bracket test below would then reject
         * next == p and bisect, 6 or 21 evaluations instead of 1, to a p* off by 1e-6. */
        if (next == p)
            break;
        if (!(next > lo && next < hi))
            next = isfinite(hi) ? 0.5 * (lo + hi) : 2.0 * p;
        step = next - p;
        p = next;
        if (fabs(step) <= RIEMANN_TOLERANCE * next)
            break;
    }
    *p_star = p;
    *u_star = 0.5 * (u_l + u_r) + 0.5 * ((f_r + d_r * step) - (f_l + d_l * step));
}

/* Toro's adaptive non-iterative solver (section 9.5.2, Q_user = 2): p* and u* without
 * iterations, from the estimate that suits the pair.  Where p_L, p_R and the PVRS
 * pressure are all within a factor 2, the linearised solution (4.47, 9.20), exact to
 * second order in the jump.  (Toro asks the PVRS pressure to lie between p_L and p_R;
 * the wider test keeps mildly separating and approaching pairs, most of a run's,
 * from the powers and roots of the other estimates: Sedov 32^3 costs 2.1 times plain
 * SPH per update with it, 2.3 with Toro's; the errors differ by at most 5%.)  Where the PVRS
 * pressure is below both, the two-rarefaction solution (4.46), exact for two
 * rarefactions; else the two-shock one (4.48), unless it falls below both pressures,
 * where two shocks cannot be and the two-rarefaction one is taken (Toro's solver has
 * no such test: its two-shock p* goes negative for some strongly separating pairs).
 * u* is (4.9) with each estimate's own f_L, f_R.  Every branch and test is symmetric
 * under the mirror, as riemann_star's.  Same arguments as riemann_star. */
static inline void riemann_adaptive(double rho_l, double u_l, double p_l, double c_l,
                                    double rho_r, double u_r, double p_r, double c_r,
                                    const struct riemann_gas *g, double *p_star,
                                    double *u_star)
{
    if (riemann_vacuum(u_l, c_l, u_r, c_r, g, p_star, u_star))
        return;
    double u_mean = 0.5 * (u_l + u_r), p_min = MIN(p_l, p_r), p_max = MAX(p_l, p_r);
    double p_pv = pvrs_pressure(rho_l, u_l, p_l, c_l, rho_r, u_r, p_r, c_r);
    if (MAX(p_max, p_pv) < 2.0 * MIN(p_min, p_pv)) {
        *p_star = p_pv; /* u* of 9.20: (p_L - p_R) / (2 rho_mean c_mean) */
        *u_star = u_mean + 2.0 * (p_l - p_r) / ((rho_l + rho_r) * (c_l + c_r));
        return;
    }
    if (p_pv >= p_min) {
        double g_l = tsrs_weight(p_pv, rho_l, p_l, g), g_r = tsrs_weight(p_pv, rho_r, p_r, g);
        double p = (g_l * p_l + g_r * p_r - (u_r - u_l)) / (g_l + g_r);
        if (p >= p_min) {
            *p_star = p; /* u* (4.9) with f_K = (p* - p_K) g_K */
            *u_star = u_mean + 0.5 * ((p - p_r) * g_r - (p - p_l) * g_l);
            return;
        }
    }
    /* f_K = fan c_K ((p* / p_K)^z - 1) (4.7), (p* / p_K)^z = p*^z / p_K^z */
    double pz_l, pz_r, pz = trrs_power(u_l, p_l, c_l, u_r, p_r, c_r, g, &pz_l, &pz_r);
    *p_star = pow(pz, 1.0 / g->z);
    *u_star = u_mean + 0.5 * g->fan * (c_r * (pz / pz_r - 1.0) - c_l * (pz / pz_l - 1.0));
}

/* The pair solver of gsph.h: the exact one, or with -DGSPH_ANRS Toro's adaptive
 * non-iterative one (docs/options.md). */
#ifdef GSPH_ANRS
#define riemann_pair riemann_adaptive
#else
#define riemann_pair riemann_star
#endif

#endif /* RIEMANN_H */
