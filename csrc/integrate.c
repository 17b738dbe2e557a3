/* integrate.c -- the kick-drift-kick leapfrog between two output times, as in the
 * slides and GADGET-2: a half kick, a drift, the forces at the new positions with
 * velocities and entropies predicted there to first order, a second half kick.  The
 * C side runs many steps without returning to Python and lands exactly on t_end:
 * the remaining interval is split into equal steps no longer than the Courant step.
 *
 * Also what the individual time steps (integrate_individual.c) share with it: the
 * kick, drift and synchronisation of a particle, the force pass, the global step's
 * loop (for their intervals of global steps), the health checks and their messages,
 * the clock, and run_init and run_resume, which call the hooks each integrator
 * defines.  The shared functions are extern, declared in sph.h, not
 * static inline in a header: each exists once, and sph.h holds no integrator bodies.
 * The per-particle ones are defined `inline` here so that the global step's loops
 * still inline them (sph.h's declarations without `inline` make these the external
 * definitions); with -ffp-contract=off (setup.py) the individual steps' calls to
 * them compute the same bits as an inlined body would.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "sph.h"

/* What the messages of a run gone unstable add about the viscosity: GSPH builds have
 * none, and there the entropy limit of the step (timestep.c) can shrink it too. */
#ifdef GSPH
#define WEAK_VISCOSITY ""
#define RAISE_VISCOSITY ""
#define DRAINED_ENTROPY "; a particle expanding into near vacuum (a free end, a lone " \
                        "particle), whose entropy Godunov SPH's pair work drains, shrinks " \
                        "the step as well: add particles there or use a periodic box"
#else
#define WEAK_VISCOSITY " or the viscosity too weak"
#define RAISE_VISCOSITY " or raise ArtBulkViscConst"
#define DRAINED_ENTROPY ""
#endif

double wall_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

#ifdef REDUCEVISC
/* alpha stays in [MinAlpha, ArtBulkViscConst]: the source term can overshoot the
 * maximum in one explicit step at a strong shock. */
static inline double clamp_alpha(double a, const struct params *par)
{
    return fmin(fmax(a, par->MinAlpha), par->ArtBulkViscConst);
}
#endif

inline void kick_particle(struct particle *p, const struct params *par, double dt)
{
    for (int d = 0; d < DIM; d++)
        p->Vel[d] += p->Acc[d] * dt;
    p->Entropy += p->DtEntropy * dt;
#ifdef REDUCEVISC
    p->Alpha = clamp_alpha(p->Alpha + p->DtAlpha * dt, par);
#else
    (void)par;
#endif
}

/* Predict velocity, entropy (and alpha) to tau after the middle of the particle's
 * step, where the half kick put Vel, Entropy and Alpha: v(t) = v(t_begin) + a (t -
 * t_begin) = Vel + a tau. */
inline void predict_particle(struct particle *p, const struct params *par, double tau)
{
    for (int d = 0; d < DIM; d++)
        p->VelPred[d] = p->Vel[d] + p->Acc[d] * tau;
    p->EntropyPred = p->Entropy + p->DtEntropy * tau;
#ifdef REDUCEVISC
    p->AlphaPred = clamp_alpha(p->Alpha + p->DtAlpha * tau, par);
#else
    (void)par;
#endif
}

/* Drift the position by dt and predict to tau (predict_particle).  h is predicted
 * too, from rho ~ exp(-div v t) and h ~ rho^(-1/D) (as GADGET-2's drift does): it is
 * only the first guess of the h iteration, which then needs fewer passes. */
inline void drift_particle(struct particle *p, const struct params *par, double dt,
                           double tau)
{
    for (int d = 0; d < DIM; d++)
        p->Pos[d] = wrap_position(p->Pos[d] + p->Vel[d] * dt);
    p->Hsml *= exp(p->DivVel * dt / DIM);
    predict_particle(p, par, tau);
}

/* After the second half kick the predicted values are the synchronised ones. */
inline void synchronise_particle(struct particle *p)
{
    for (int d = 0; d < DIM; d++)
        p->VelPred[d] = p->Vel[d];
    p->EntropyPred = p->Entropy;
#ifdef REDUCEVISC
    p->AlphaPred = p->Alpha;
#endif
}

static void synchronise(struct particle *P, int npart)
{
#pragma omp parallel for if (npart > PARALLEL_MIN) \
    default(none) shared(P, npart) schedule(static)
    for (int i = 0; i < npart; i++)
        synchronise_particle(&P[i]);
}

static int fail(struct run_state *s, int code, const char *msg)
{
    s->err.code = code;
    snprintf(s->err.msg, ERRMSG_LEN, "%s", msg);
    return -1;
}

int fail_collapse(struct run_state *s, double dt)
{
    char msg[ERRMSG_LEN];
    snprintf(msg, sizeof(msg),
             "the time step collapsed to %g (below %g) at step %lld, t = %.10g; "
             "lower CourantFac" RAISE_VISCOSITY DRAINED_ENTROPY,
             dt, s->DtMin, s->Step, s->Time);
    return fail(s, RUN_TIMESTEP_COLLAPSE, msg);
}

/* Density and hydro force of the active particles (all of them with the global step)
 * at the present positions, on a tree already built. */
int compute_forces(struct run_state *s, struct particle *P, int npart,
                   const struct params *par)
{
    if (compute_density(P, npart, par, &s->tree, &s->err))
        return -1;
    compute_eos(P, npart, par, &s->tree);
#ifdef CULLEN_DEHNEN
    update_viscosity_switch(P, npart, par, &s->tree, s->Time, 0);
#endif
    if (compute_hydro_force(P, npart, par, &s->tree))
        return fail(s, RUN_NO_MEMORY, "out of memory in the neighbour search");
    return 0;
}

int build_tree(struct run_state *s, struct particle *P, int npart)
{
    if (tree_build(&s->tree, P, npart))
        return fail(s, RUN_NO_MEMORY, "out of memory building the tree");
    return 0;
}

/* Every field the step uses, and the particle's energy per mass v^2/2 + P/rho (up to
 * a factor of u): a velocity of 1e160 is finite, but its square, which the
 * conservation log sums, is not. */
static int finite_particle(const struct particle *p)
{
    double sum = p->Entropy + p->Density + p->Hsml + p->DtEntropy + p->Pressure;
    double v2 = 0.0;
    for (int d = 0; d < DIM; d++) {
        sum += p->Pos[d] + p->Vel[d] + p->Acc[d];
        v2 += p->Vel[d] * p->Vel[d];
    }
    return isfinite(sum) && isfinite(0.5 * v2 + p->Pressure / p->Density);
}

static void describe_particle(char *buf, size_t len, const struct particle *p)
{
    int n = snprintf(buf, len, "ID %lld at x = (", p->ID);
    for (int d = 0; d < DIM && n < (int)len; d++)
        n += snprintf(buf + n, len - n, d ? ", %g" : "%g", p->Pos[d]);
    if (n < (int)len)
        snprintf(buf + n, len - n,
                 "), v[0] = %g, rho = %g, entropy A = %g, h = %g, neighbours %g",
                 p->Vel[0], p->Density, p->Entropy, p->Hsml, p->NumNgb);
}

inline int healthy(const struct particle *p)
{
    return finite_particle(p) && p->Density > 0.0 && p->Entropy > 0.0;
}

/* Stop a run that has gone unphysical, naming the particle P[bad], the check and a
 * fix; nothing to do when bad == npart. */
int report_unhealthy(struct run_state *s, const struct particle *P, int npart, int bad)
{
    if (bad == npart)
        return 0;
    const struct particle *p = &P[bad];
    char who[512];
    describe_particle(who, sizeof(who), p);
    const char *check, *fix;
    if (s->Step == 0) { /* nothing has been integrated yet: the set-up is at fault */
        check = !finite_particle(p) ? "a field or the energy is NaN or Inf"
                : !(p->Density > 0.0) ? "density > 0" : "entropy > 0";
        fix = "the initial state is not usable: check Gamma, Nngb and the states in the "
              "parameter file";
    } else if (!finite_particle(p)) {
        check = "a field or the energy is NaN or Inf";
        fix = "the step was too long" WEAK_VISCOSITY " for this flow: lower CourantFac"
              RAISE_VISCOSITY;
    } else if (!(p->Density > 0.0)) {
        check = "density > 0";
        fix = "check the initial conditions and Nngb";
    } else {
        check = "entropy > 0";
#ifdef AC
        fix = "artificial conduction removed more heat than the particle had: lower "
              "ArtBulkCondConst or CourantFac";
#else
        fix = "lower CourantFac" DRAINED_ENTROPY;
#endif
    }
    s->err.code = RUN_UNPHYSICAL;
    s->err.particle = bad;
    snprintf(s->err.msg, ERRMSG_LEN, "check '%s' failed at step %lld, t = %.10g: particle %s. Likely fix: %s.",
             check, s->Step, s->Time, who, fix);
    return -1;
}

static int check_health(struct run_state *s, const struct particle *P, int npart)
{
    int bad = npart;
#pragma omp parallel for if (npart > PARALLEL_MIN) \
    default(none) shared(P, npart) reduction(min : bad) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        if (!healthy(&P[i]) && i < bad)
            bad = i;
    return report_unhealthy(s, P, npart, bad);
}

static void kick(struct particle *P, int npart, const struct params *par, double dt)
{
#pragma omp parallel for if (npart > PARALLEL_MIN) \
    default(none) shared(P, npart, par, dt) schedule(static)
    for (int i = 0; i < npart; i++)
        kick_particle(&P[i], par, dt);
}

static void drift(struct particle *P, int npart, const struct params *par, double dt)
{
#pragma omp parallel for if (npart > PARALLEL_MIN) \
    default(none) shared(P, npart, par, dt) schedule(static)
    for (int i = 0; i < npart; i++)
        drift_particle(&P[i], par, dt, 0.5 * dt);
}

/* The global step: every particle is kicked, drifted and updated in every step, whose
 * length is the Courant step s->Dt of the last forces, shortened so that the steps
 * land on t_end.  The individual steps take it for an output interval where it would
 * update fewer particles than their bins (integrate_individual.c). */
int run_global_steps(struct run_state *s, struct particle *P, int npart,
                     const struct params *par, double t_end, double max_seconds)
{
    double start = wall_seconds();
    while (s->Time < t_end) {
        if (!(s->Dt >= s->DtMin))
            return fail_collapse(s, s->Dt);
        double remaining = t_end - s->Time;
        double nsteps = ceil(remaining / s->Dt);
        double dt = remaining / nsteps;
        kick(P, npart, par, 0.5 * dt);
        drift(P, npart, par, dt);
        s->Time = nsteps <= 1.0 ? t_end : s->Time + dt;
        if (build_tree(s, P, npart))
            return -1;
        mark_all_active(s, npart);
        s->tree.final_step = nsteps <= 1.0;
        if (compute_forces(s, P, npart, par))
            return -1;
        kick(P, npart, par, 0.5 * dt);
        synchronise(P, npart);
        s->Step++;
        s->Updates += npart;
        s->Dt = global_timestep(P, npart, par);
        if (check_health(s, P, npart))
            return -1;
        if (wall_seconds() - start > max_seconds)
            break;
    }
    return 0;
}

#ifndef INDIVIDUAL_TIMESTEPS /* the global step (individual: integrate_individual.c) */

/* The hooks of run_init and run_resume (sph.h): every particle is always active, the
 * first step is the Courant step of the start's forces, and a restart's step comes
 * with its state. */
void mark_all_active(struct run_state *s, int npart)
{
    (void)s;
    (void)npart;
}

int begin_first_steps(struct run_state *s, struct particle *P, int npart,
                      const struct params *par)
{
    s->Dt = global_timestep(P, npart, par);
    return 0;
}

void resume_timeline(struct run_state *s, struct particle *P, int npart)
{
    (void)s, (void)P, (void)npart;
}

int run_evolve(struct run_state *s, struct particle *P, int npart,
               const struct params *par, double t_end, double max_seconds)
{
    return run_global_steps(s, P, npart, par, t_end, max_seconds);
}

/* For the progress line and the tests: -1 for the active particles, the bins and the
 * wake-ups, as every particle is updated in every step. */
void run_time_bins(const struct run_state *s, int *nactive, int *min_bin, int *max_bin,
                   long long *woken)
{
    (void)s;
    *nactive = *min_bin = *max_bin = -1;
    *woken = -1;
}
#endif /* the global step */

int run_init(struct run_state *s, struct particle *P, int npart, const struct params *par,
             double time, int initial_entropy)
{
    memset(&s->err, 0, sizeof(s->err));
    s->Time = time;
    s->Step = 0;
    s->Updates = 0; /* the start's forces are not counted: a step's are */
    if (tree_alloc(&s->tree, npart))
        return fail(s, RUN_NO_MEMORY, "out of memory allocating the tree");
    synchronise(P, npart);
    if (build_tree(s, P, npart))
        return -1;
    mark_all_active(s, npart);
    s->tree.h_guessed = 1;
    int failed = compute_density(P, npart, par, &s->tree, &s->err);
    s->tree.h_guessed = 0;
    if (failed)
        return -1;
    /* The initial conditions give u (GADGET-2 style, A = (gamma-1) u / rho^(gamma-1))
     * or P (pressure equilibrium, A = P / rho^gamma) in the entropy field; either is
     * converted with the SPH density of the initial positions. */
    double gamma = par->Gamma;
    if (initial_entropy != ENTROPY_GIVEN) {
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(P, npart, gamma, initial_entropy) schedule(static)
        for (int i = 0; i < npart; i++) {
            double rho = P[i].Density, given = P[i].Entropy;
            P[i].Entropy = initial_entropy == ENTROPY_FROM_U
                               ? (gamma - 1.0) * given / pow(rho, gamma - 1.0)
                               : given / pow(rho, gamma);
            P[i].EntropyPred = P[i].Entropy;
        }
    }
    compute_eos(P, npart, par, &s->tree);
#ifdef CULLEN_DEHNEN
    update_viscosity_switch(P, npart, par, &s->tree, time, 1);
#endif
    if (compute_hydro_force(P, npart, par, &s->tree))
        return fail(s, RUN_NO_MEMORY, "out of memory in the neighbour search");
    /* the health first: a NaN would also collapse the first step */
    return check_health(s, P, npart) || begin_first_steps(s, P, npart, par);
}

/* Continue from a saved state (a restart) whose accelerations, rates and time step
 * (or time bins) were stored with it: nothing is recomputed, so the run goes on bit
 * for bit. */
int run_resume(struct run_state *s, struct particle *P, int npart, double time,
               long long step, double dt, long long updates)
{
    memset(&s->err, 0, sizeof(s->err));
    s->Time = time;
    s->Step = step;
    s->Dt = dt;
    s->Updates = updates;
    if (tree_alloc(&s->tree, npart))
        return fail(s, RUN_NO_MEMORY, "out of memory allocating the tree");
    synchronise(P, npart);
    resume_timeline(s, P, npart);
    return check_health(s, P, npart);
}

void run_free(struct run_state *s) { tree_free(&s->tree); }
