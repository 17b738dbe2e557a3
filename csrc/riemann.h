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

/* Toro's adaptive starting pressure: PVRS (4.47) for a mild jump, the two-rarefaction
 * (4.46) or the two-shock (4.48) estimate otherwise.  (Toro takes PVRS only when it
 * lies between p_L and p_R; as a start of Newton it serves for any mild jump, which
 * spares most separating pairs the three powers of the two-rarefaction estimate.) */
static inline double riemann_guess(double rho_l, double u_l, double p_l, double c_l,
                                   double rho_r, double u_r, double p_r, double c_r,
                                   const struct riemann_gas *g)
{
    double p_min = MIN(p_l, p_r), p_max = MAX(p_l, p_r);
    double p_pv = 0.5 * (p_l + p_r) - 0.125 * (u_r - u_l) * (rho_l + rho_r) * (c_l + c_r);
    if (p_max < 2.0 * p_min && p_pv > 0.0)
        return p_pv;
    if (p_pv < p_min) {
        double num = c_l + c_r - 0.5 * (g->gamma - 1.0) * (u_r - u_l);
        return pow(num / (c_l / pow(p_l, g->z) + c_r / pow(p_r, g->z)), 1.0 / g->z);
    }
    double p_hat = MAX(0.0, p_pv);
    double g_l = sqrt(g->shock_a / (rho_l * (p_hat + g->shock_b * p_l)));
    double g_r = sqrt(g->shock_a / (rho_r * (p_hat + g->shock_b * p_r)));
    return (g_l * p_l + g_r * p_r - (u_r - u_l)) / (g_l + g_r);
}

/* p* and u* of the Riemann problem (rho, u, p, c)_L | (rho, u, p, c)_R, all rho, p > 0.
 * States that would open a vacuum between them (u_R - u_L >= 2 (c_L + c_R)/(gamma - 1),
 * Toro 4.40) have p* = 0: the gas does not push, and u* (then multiplied by p* = 0
 * everywhere it is used) is the mean velocity. */
static inline void riemann_star(double rho_l, double u_l, double p_l, double c_l,
                                double rho_r, double u_r, double p_r, double c_r,
                                const struct riemann_gas *g, double *p_star, double *u_star)
{
    double du = u_r - u_l;
    if (du >= g->fan * (c_l + c_r)) {
        *p_star = 0.0;
        *u_star = 0.5 * (u_l + u_r);
        return;
    }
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

#endif /* RIEMANN_H */
