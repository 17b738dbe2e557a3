/* timestep.c -- the Courant time step, and with INDIVIDUAL_TIMESTEPS the time bins and
 * the time-step limiter.
 *
 *   dt_i = CourantFac h_i / max_j (c_i + c_j - 3 min(0, w_ij))     (Monaghan 1997)
 *
 * With AC, conduction can lower a particle's entropy, and so can Godunov SPH's work
 * term (GSPH, gsph.h) where a particle expands faster than its pairs' interfaces (a
 * free end, a rarefaction into near vacuum), and IAD's term where the pair forces'
 * work on a particle is less than P/rho^2 drho/dt (hydro.c); the step is also limited so that no
 * particle loses more than the fraction CourantFac of its entropy in one step,
 * dt_i <= CourantFac A_i / |dA_i/dt|.  That keeps A > 0, and the entropy predicted to
 * the force time too (the slides warn that too much conduction drives entropy
 * negative), at the cost of smaller steps where the entropy falls fast.  The global step is the minimum, which is independent of the
 * order of the reduction and hence of the thread count.
 */
#include <math.h>
#include <stdint.h>

#include "sph.h"

double particle_timestep(const struct particle *p, const struct params *par)
{
    double dt = par->CourantFac * p->Hsml / p->MaxSignalVel;
#if defined(AC) || defined(GSPH) || defined(IAD)
    if (p->DtEntropy < 0.0)
        dt = fmin(dt, par->CourantFac * p->Entropy / -p->DtEntropy);
#endif
    return dt;
}

#ifdef INDIVIDUAL_TIMESTEPS
/* 2^-b, 0 <= b <= TIMEBIN_MAX + 1, from its bits: DtOutput * 2^-b is then exact, the
 * value of ldexp(DtOutput, -b), without ldexp's call, which in a 1-D tube with
 * individual steps took 6% of the run (timestep_bin is called twice per update). */
static inline double half_power(long long b)
{
    union { uint64_t bits; double value; } power = {(uint64_t)(1023 - b) << 52};
    return power.value;
}

/* The bin of a step dt: the smallest b >= 0 with DtOutput / 2^b <= dt, so bin 0 for
 * any dt >= DtOutput; TIMEBIN_MAX + 1 when no bin is that short, or dt is NaN (the
 * run stops on it as on a collapsed step). */
long long timestep_bin(double dt, const struct params *par)
{
    if (!(dt > 0.0)) /* NaN, or nothing: no bin is short enough */
        return TIMEBIN_MAX + 1;
    int e;
    frexp(par->DtOutput / dt, &e); /* DtOutput / dt < 2^e: bin e is short enough */
    long long b = MAX(0, e - 2);   /* or e - 1, or, for the rounding, e - 2 */
    while (b <= TIMEBIN_MAX && !(par->DtOutput * half_power(b) <= dt))
        b++;
    return b;
}

/* *bin = max(*bin, least), atomically: several threads may raise the same particle's
 * wake_bin; a maximum of integers comes out the same in any order. */
static inline void raise_bin(int *bin, int least)
{
    int seen = __atomic_load_n(bin, __ATOMIC_RELAXED);
    while (seen < least &&
           !__atomic_compare_exchange_n(bin, &seen, least, 1, __ATOMIC_RELAXED,
                                        __ATOMIC_RELAXED))
        ;
}

/* The time-step limiter (Saitoh & Makino 2009; SWIFT's timestep_limiter_iact.h), in
 * the force pass of particle i, whose step ends now, over its force neighbours, the
 * n of ngb[] and the m of more[]: i's next step is at most 2^TIMEBIN_LIMIT times
 * theirs, and theirs at most 2^TIMEBIN_LIMIT times the one i is about to take (from
 * its own criterion and the first condition).  A sleeping neighbour whose wake_bin so
 * rises above its bin is woken at the end of this step (integrate_individual.c,
 * Durier & Dalla Vecchia 2012). */
/* The shortest bin (largest number) among the n particles idx[], at least `most`. */
static long long shortest_bin(const struct tree *t, const int *idx, int n, long long most)
{
    for (int k = 0; k < n; k++)
        most = MAX(most, t->hydro[idx[k]].TimeBin);
    return most;
}

static void raise_bins(const struct tree *t, const int *idx, int n, int least)
{
    for (int k = 0; k < n; k++)
        raise_bin(&t->wake_bin[idx[k]], least);
}

void limit_neighbours(const struct tree *t, const struct particle *P, int i,
                      const int *ngb, int n, const int *more, int m,
                      const struct params *par)
{
    long long most = shortest_bin(t, more, m, shortest_bin(t, ngb, n, 0));
    int next = (int)MAX(timestep_bin(particle_timestep(&P[i], par), par),
                        most - TIMEBIN_LIMIT);
    raise_bin(&t->wake_bin[i], next);
    raise_bins(t, ngb, n, next - TIMEBIN_LIMIT);
    raise_bins(t, more, m, next - TIMEBIN_LIMIT);
}
#else
double global_timestep(const struct particle *P, int npart, const struct params *par)
{
    double dt = INFINITY;
#pragma omp parallel for if (npart > PARALLEL_MIN) \
    default(none) shared(P, npart, par) reduction(min : dt) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        dt = fmin(dt, particle_timestep(&P[i], par));
    return dt;
}
#endif
