/* kernel.h -- the SPH kernel with compact support h, u = r/h; it exists only here.
 *
 * Default: the cubic spline (Monaghan 1992, in the normalisation of Springel &
 * Hernquist 2002),
 *   W(r, h) = sigma / h^D * w(u),
 *   w(u) = 1 - 6u^2 + 6u^3 (0 <= u <= 1/2),  2(1-u)^3 (1/2 <= u <= 1),  0 otherwise,
 * sigma = 4/3, 40/(7 pi), 8/pi for D = 1, 2, 3.
 *
 * -DWENDLAND_C4: the Wendland C4 function (Dehnen & Aly 2012, table 1), which has no
 * pairing instability however many neighbours it is given:
 *   w(u) = (1-u)^5 (1 + 5u + 8u^2)            (D = 1, sigma = 3/2),
 *   w(u) = (1-u)^6 (1 + 6u + 35/3 u^2)        (D = 2, 3; sigma = 9/pi, 495/(32 pi)).
 *
 * -DWENDLAND_C6: the Wendland C6 function (Dehnen & Aly 2012, table 1), smoother
 * still, for the larger neighbour numbers at which a high-order kernel pays:
 *   w(u) = (1-u)^7 (1 + 7u + 19u^2 + 21u^3)   (D = 1, sigma = 55/32),
 *   w(u) = (1-u)^8 (1 + 8u + 25u^2 + 32u^3)   (D = 2, 3; sigma = 78/(7 pi), 1365/(64 pi)).
 */
#ifndef KERNEL_H
#define KERNEL_H

#include <math.h>

#include "sph.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#if DIM == 1
#define VOLUME_FACTOR 2.0 /* alpha_D in alpha_D h^D rho = m Nngb */
#elif DIM == 2
#define VOLUME_FACTOR M_PI
#else
#define VOLUME_FACTOR (4.0 * M_PI / 3.0)
#endif

#if defined(WENDLAND_C4) && defined(WENDLAND_C6)
#error "-DWENDLAND_C4 and -DWENDLAND_C6 are two kernels: keep one OPT line"
#endif

#ifdef WENDLAND_C6
#if DIM == 1
#define KERNEL_NORM (55.0 / 32.0)
#elif DIM == 2
#define KERNEL_NORM (78.0 / (7.0 * M_PI))
#else
#define KERNEL_NORM (1365.0 / (64.0 * M_PI))
#endif
#elif defined(WENDLAND_C4)
#if DIM == 1
#define KERNEL_NORM 1.5
#elif DIM == 2
#define KERNEL_NORM (9.0 / M_PI)
#else
#define KERNEL_NORM (495.0 / (32.0 * M_PI))
#endif
#else
#if DIM == 1
#define KERNEL_NORM (4.0 / 3.0)
#elif DIM == 2
#define KERNEL_NORM (40.0 / (7.0 * M_PI))
#else
#define KERNEL_NORM (8.0 / M_PI)
#endif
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

#ifdef WENDLAND_C6
/* Dimensionless shape w(u) of the Wendland C6 function, with a = (1-u)_+. */
static inline double kernel_shape(double u)
{
    double a = positive_part(1.0 - u), a2 = a * a, a4 = a2 * a2, a7 = a4 * a2 * a;
#if DIM == 1
    return a7 * (1.0 + u * (7.0 + u * (19.0 + 21.0 * u)));
#else
    return a7 * a * (1.0 + u * (8.0 + u * (25.0 + 32.0 * u)));
#endif
}

/* Derivative dw/du: -6 u (3 + 18u + 35u^2) a^6 (D = 1), -22 u (1 + 7u + 16u^2) a^7
 * (D = 2, 3). */
static inline double kernel_shape_deriv(double u)
{
    double a = positive_part(1.0 - u), a2 = a * a, a6 = a2 * a2 * a2;
#if DIM == 1
    return -6.0 * u * (3.0 + u * (18.0 + 35.0 * u)) * a6;
#else
    return -22.0 * u * (1.0 + u * (7.0 + 16.0 * u)) * a6 * a;
#endif
}
#elif defined(WENDLAND_C4)
/* Dimensionless shape w(u) of the Wendland C4 function, with a = (1-u)_+. */
static inline double kernel_shape(double u)
{
    double a = positive_part(1.0 - u), a2 = a * a, a5 = a2 * a2 * a;
#if DIM == 1
    return a5 * (1.0 + u * (5.0 + 8.0 * u));
#else
    return a5 * a * (1.0 + u * (6.0 + (35.0 / 3.0) * u));
#endif
}

/* Derivative dw/du: -14 u (1 + 4u) a^4 (D = 1), -(56/3) u (1 + 5u) a^5 (D = 2, 3). */
static inline double kernel_shape_deriv(double u)
{
    double a = positive_part(1.0 - u), a2 = a * a;
#if DIM == 1
    return -14.0 * u * (1.0 + 4.0 * u) * a2 * a2;
#else
    return -(56.0 / 3.0) * u * (1.0 + 5.0 * u) * a2 * a2 * a;
#endif
}
#else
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
#endif /* the kernels */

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
