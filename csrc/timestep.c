/* timestep.c -- the global Courant time step.
 *
 *   dt_i = CourantFac h_i / max_j (c_i + c_j - 3 min(0, w_ij))     (Monaghan 1997)
 *
 * With AC, conduction can lower a particle's entropy, and so can Godunov SPH's work
 * term (GSPH, gsph.h) where a particle expands faster than its pairs' interfaces (a
 * free end, a rarefaction into near vacuum); the step is also limited so that no
 * particle loses more than the fraction CourantFac of its entropy in one step,
 * dt_i <= CourantFac A_i / |dA_i/dt|.  That keeps A > 0, and the entropy predicted to
 * the force time too (the slides warn that too much conduction drives entropy
 * negative), at the cost of smaller steps where the entropy falls fast.  The global step is the minimum, which is independent of the
 * order of the reduction and hence of the thread count.
 */
#include <math.h>

#include "sph.h"

static inline double particle_timestep(const struct particle *p, const struct params *par)
{
    double dt = par->CourantFac * p->Hsml / p->MaxSignalVel;
#if defined(AC) || defined(GSPH)
    if (p->DtEntropy < 0.0)
        dt = fmin(dt, par->CourantFac * p->Entropy / -p->DtEntropy);
#endif
    return dt;
}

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
