/* kernel.h -- the cubic spline kernel with compact support h (Monaghan 1992, in the
 * normalisation of Springel & Hernquist 2002), u = r/h:
 *
 *   W(r, h) = sigma / h^D * w(u),
 *   w(u) = 1 - 6u^2 + 6u^3 (0 <= u <= 1/2),  2(1-u)^3 (1/2 <= u <= 1),  0 otherwise,
 *
 * sigma = 4/3, 40/(7 pi), 8/pi for D = 1, 2, 3.  The kernel exists only here.
 */
#ifndef KERNEL_H
#define KERNEL_H

#include <math.h>

#include "sph.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#if DIM == 1
#define KERNEL_NORM (4.0 / 3.0)
#define VOLUME_FACTOR 2.0 /* alpha_D in alpha_D h^D rho = m Nngb */
#elif DIM == 2
#define KERNEL_NORM (40.0 / (7.0 * M_PI))
#define VOLUME_FACTOR M_PI
#else
#define KERNEL_NORM (8.0 / M_PI)
#define VOLUME_FACTOR (4.0 * M_PI / 3.0)
#endif

/* h^D for the kernel normalisation. */
static inline double pow_dim(double h)
{
#if DIM == 1
    return h;
#elif DIM == 2
    return h * h;
#else
    return h * h * h;
#endif
}

/* max(0, x), exactly, as arithmetic: gcc turns a max() with 0 into a branch around
 * the products that use it, and the pair loops call it for u spread over [0, 1),
 * where such a branch would often be mispredicted. */
static inline double positive_part(double x)
{
    return 0.5 * (x + fabs(x));
}

/* Dimensionless shape w(u), written as the M4 B-spline's truncated powers,
 * w = 2 (1-u)_+^3 - 8 (1/2-u)_+^3: the piecewise form above without branches. */
static inline double kernel_shape(double u)
{
    double a = positive_part(1.0 - u), b = positive_part(0.5 - u);
    return 2.0 * a * a * a - 8.0 * b * b * b;
}

/* Derivative dw/du = -6 (1-u)_+^2 + 24 (1/2-u)_+^2. */
static inline double kernel_shape_deriv(double u)
{
    double a = positive_part(1.0 - u), b = positive_part(0.5 - u);
    return 24.0 * b * b - 6.0 * a * a;
}

/* W(r, h) and dW/dr(r, h), exactly zero from r = h on. */
static inline void kernel_eval(double r, double h, double *wk, double *dwk)
{
    if (r >= h) {
        *wk = *dwk = 0.0;
        return;
    }
    double hinv = 1.0 / h;
    double norm = KERNEL_NORM / pow_dim(h);
    double u = r * hinv;
    *wk = norm * kernel_shape(u);
    *dwk = norm * hinv * kernel_shape_deriv(u);
}

/* The factor of dW/dr = kernel_deriv_norm(h) w'(r/h), for loops that take it once
 * per particle rather than once per pair. */
static inline double kernel_deriv_norm(double h)
{
    return KERNEL_NORM / (pow_dim(h) * h);
}

#endif /* KERNEL_H */
