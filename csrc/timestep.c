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
/* x = m 2^e with 1 <= m < 2, for a finite x > 0 or +inf: e, and m's 52 fraction bits
 * (a subnormal x is scaled by 2^64 first, which is exact). */
static inline void split_binary(double x, long long *e, uint64_t *fraction)
{
    union { double value; uint64_t bits; } u = {x};
    long long scale = 0;
    if ((u.bits >> 52) == 0) {
        u.value = x * 0x1p64;
        scale = 64;
    }
    *e = (long long)(u.bits >> 52) - 1023 - scale;
    *fraction = u.bits & ((1ULL << 52) - 1);
}

/* The bin of a step dt: the smallest b >= 0 with DtOutput / 2^b <= dt, so bin 0 for
 * any dt >= DtOutput; TIMEBIN_MAX + 1 when no bin is that short, or dt is NaN (the
 * run stops on it as on a collapsed step).  With DtOutput = m1 2^e1 and dt = m2 2^e2
 * (1 <= m < 2), b = e1 - e2 is enough when m1 <= m2 and b = e1 - e2 + 1 is needed
 * otherwise (then 2 m1 >= 2 > m2): exact, from the bits, without the division and
 * the libm calls that took 6% of a 1-D tube with individual steps. */
long long timestep_bin(double dt, const struct params *par)
{
    if (!(dt > 0.0)) /* NaN, or nothing: no bin is short enough */
        return TIMEBIN_MAX + 1;
    long long e_out, e_dt;
    uint64_t m_out, m_dt;
    split_binary(par->DtOutput, &e_out, &m_out);
    split_binary(dt, &e_dt, &m_dt);
    long long b = e_out - e_dt + (m_out > m_dt);
    return MIN(MAX(b, 0), TIMEBIN_MAX + 1);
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
 * Durier & Dalla Vecchia 2012).  In an interval of global steps only its last step
 * calls this (sph.h: limiting). */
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
#endif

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
