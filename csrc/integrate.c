/* integrate.c -- the kick-drift-kick leapfrog between two output times, as in the
 * slides and GADGET-2: a half kick, a drift, the forces at the new positions with
 * velocities and entropies predicted there to first order, a second half kick.  The
 * C side runs many steps without returning to Python and lands exactly on t_end:
 * the remaining interval is split into equal steps no longer than the Courant step.
 *
 * With INDIVIDUAL_TIMESTEPS every particle steps in its own time bin (sph.h): at each
 * tick where some steps end, all particles are drifted there, the ones whose steps end
 * (the active ones) get density and force and their second half kick, and begin
 * their next step in the bin their own criterion and the limiter allow (timestep.c);
 * a sleeping particle that an active neighbour needs on a shorter step is woken
 * (Durier & Dalla Vecchia 2012).  An output is a tick where every step ends.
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

static double wall_seconds(void)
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

static inline void kick_particle(struct particle *p, const struct params *par, double dt)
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

/* Drift the position by dt and predict velocity, entropy (and alpha) to the new time,
 * tau after the middle of the particle's step (where the half kick put Vel, Entropy
 * and Alpha): v(t) = v(t_begin) + a (t - t_begin) = Vel + a tau.  h is predicted too,
 * from rho ~ exp(-div v t) and h ~ rho^(-1/D) (as GADGET-2's drift does): it is only
 * the first guess of the h iteration, which then needs fewer passes. */
static inline void drift_particle(struct particle *p, const struct params *par, double dt,
                                  double tau)
{
    for (int d = 0; d < DIM; d++) {
        p->Pos[d] = wrap_position(p->Pos[d] + p->Vel[d] * dt);
        p->VelPred[d] = p->Vel[d] + p->Acc[d] * tau;
    }
    p->EntropyPred = p->Entropy + p->DtEntropy * tau;
    p->Hsml *= exp(p->DivVel * dt / DIM);
#ifdef REDUCEVISC
    p->AlphaPred = clamp_alpha(p->Alpha + p->DtAlpha * tau, par);
#else
    (void)par;
#endif
}

/* After the second half kick the predicted values are the synchronised ones. */
static inline void synchronise_particle(struct particle *p)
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

static int fail_collapse(struct run_state *s, double dt)
{
    char msg[256];
    snprintf(msg, sizeof(msg),
             "the time step collapsed to %g (below %g) at step %lld, t = %.10g; "
             "lower CourantFac" RAISE_VISCOSITY DRAINED_ENTROPY,
             dt, s->DtMin, s->Step, s->Time);
    return fail(s, RUN_TIMESTEP_COLLAPSE, msg);
}

/* Density and hydro force of the active particles (all of them with the global step)
 * at the present positions, on a tree already built. */
static int compute_forces(struct run_state *s, struct particle *P, int npart,
                          const struct params *par)
{
    if (compute_density(P, npart, par, &s->tree, &s->err))
        return -1;
    compute_eos(P, npart, par, &s->tree);
    if (compute_hydro_force(P, npart, par, &s->tree))
        return fail(s, RUN_NO_MEMORY, "out of memory in the neighbour search");
    return 0;
}

static int build_tree(struct run_state *s, struct particle *P, int npart)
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

static inline int healthy(const struct particle *p)
{
    return finite_particle(p) && p->Density > 0.0 && p->Entropy > 0.0;
}

/* Stop a run that has gone unphysical, naming the particle P[bad], the check and a
 * fix; nothing to do when bad == npart. */
static int report_unhealthy(struct run_state *s, const struct particle *P, int npart,
                            int bad)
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

#ifdef INDIVIDUAL_TIMESTEPS
/* ---- individual time steps ---- */

/* The particles are rebuilt into a tree at the first step of every output interval
 * and after as many particle updates as there are particles; in between the tree is
 * refitted (tree.c). */
#define REBUILD_AFTER_UPDATES 1.0 /* times the number of particles */

/* Seconds of `ticks` ticks of the present output interval. */
static inline double tick_time(const struct run_state *s, double ticks)
{
    return s->Tick * ticks;
}

static void set_interval(struct run_state *s, double start, double length)
{
    s->SegmentStart = start;
    s->SegmentLength = length;
    s->Tick = ldexp(length, -TIMEBIN_MAX);
}

static inline double bin_time(const struct run_state *s, long long bin)
{
    return tick_time(s, (double)bin_ticks(bin));
}

/* The bin of a particle's next step: its own criterion's, or the limiter's. */
static inline long long next_bin(const struct particle *p, const struct params *par,
                                 int wake_bin)
{
    return MAX(timestep_bin(particle_timestep(p, par), par), wake_bin);
}

/* Begin p's next step now, in the given bin, or in a shorter one until the present
 * tick is a multiple of the step (a step begins at a multiple of its length, so that
 * the bins meet). */
static void begin_step(const struct run_state *s, struct particle *p, long long bin)
{
    while (bin <= TIMEBIN_MAX && s->TiCurrent % bin_ticks(bin) != 0)
        bin++;
    p->TimeBin = bin;
    p->TiBegin = s->TiCurrent;
}

static void mark_all_active(struct run_state *s, int npart)
{
    memset(s->tree.active, 1, (size_t)npart);
}

/* The particles whose step ends now; returns how many. */
static int mark_active(struct run_state *s, const struct particle *P, int npart)
{
    unsigned char *active = s->tree.active;
    long long now = s->TiCurrent;
    int n = 0;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(P, npart, active, now) reduction(+ : n) schedule(static)
    for (int i = 0; i < npart; i++) {
        active[i] = P[i].TiBegin + bin_ticks(P[i].TimeBin) == now;
        n += active[i];
    }
    return n;
}

/* A step has collapsed: shorter than DtMin, or shorter than any bin. */
static inline int collapsed(const struct run_state *s, long long bin)
{
    return bin > TIMEBIN_MAX || bin_time(s, bin) < s->DtMin;
}

/* The spread lo..hi of the bins and the shortest step; or the stop of a collapsed
 * step, of particle P[bad] (none when bad == npart). */
static int note_bins(struct run_state *s, const struct particle *P, int npart,
                     const struct params *par, long long lo, long long hi, int bad)
{
    if (bad < npart)
        return fail_collapse(s, particle_timestep(&P[bad], par));
    s->MinBin = (int)lo;
    s->MaxBin = (int)hi;
    s->Dt = bin_time(s, hi);
    return 0;
}

/* At the start, every particle begins a step in the bin its criterion and the
 * limiter (from the force pass just done) allow, at a tick where an output interval
 * ends, so that the first one begins there (begin_interval). */
static int begin_first_steps(struct run_state *s, struct particle *P, int npart,
                             const struct params *par)
{
    set_interval(s, s->Time, par->DtOutput);
    s->TiCurrent = TIMEBASE;
    s->Woken = 0;
    long long lo = TIMEBIN_MAX + 1, hi = 0;
    int bad = npart;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(s, P, npart, par) \
    reduction(min : lo, bad) reduction(max : hi) schedule(static)
    for (int i = 0; i < npart; i++) {
        begin_step(s, &P[i], next_bin(&P[i], par, s->tree.wake_bin[i]));
        lo = MIN(lo, P[i].TimeBin);
        hi = MAX(hi, P[i].TimeBin);
        if (collapsed(s, P[i].TimeBin) && i < bad)
            bad = i;
    }
    return note_bins(s, P, npart, par, lo, hi, bad);
}

/* A restart begins at an output, where every step ends: the bins come with the state. */
static void resume_timeline(struct run_state *s, struct particle *P, int npart)
{
    set_interval(s, s->Time, 0.0); /* the next output interval's, in begin_interval */
    s->TiCurrent = TIMEBASE;
    s->NActive = 0;
    s->Woken = 0;
    s->MinBin = TIMEBIN_MAX;
    s->MaxBin = 0;
    for (int i = 0; i < npart; i++) {
        P[i].TiBegin = TIMEBASE;
        s->MinBin = MIN(s->MinBin, (int)P[i].TimeBin);
        s->MaxBin = MAX(s->MaxBin, (int)P[i].TimeBin);
    }
}

/* A new output interval, ticks 0 .. TIMEBASE up to t_end; every step begins at its
 * tick 0, and the tree is rebuilt at its first step. */
static void begin_interval(struct run_state *s, struct particle *P, int npart, double t_end)
{
    set_interval(s, s->Time, t_end - s->Time);
    s->TiCurrent = 0;
    s->UpdatesSinceBuild = (long long)(REBUILD_AFTER_UPDATES * npart);
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(P, npart) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        P[i].TiBegin = 0;
}

/* The first half kick of the steps that begin now; returns the next tick at which
 * a step ends. */
static long long open_steps(const struct run_state *s, struct particle *P, int npart,
                            const struct params *par)
{
    long long next = TIMEBASE;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(s, P, npart, par) \
    reduction(min : next) schedule(static)
    for (int i = 0; i < npart; i++) {
        if (P[i].TiBegin == s->TiCurrent)
            kick_particle(&P[i], par, 0.5 * bin_time(s, P[i].TimeBin));
        next = MIN(next, P[i].TiBegin + bin_ticks(P[i].TimeBin));
    }
    return next;
}

/* Every particle drifted to tick `next`, so that an active particle sees each
 * neighbour where it is then, and marked active if its step ends there (returns how
 * many).  A particle that sleeps through `next` predicts its density too,
 * rho ~ exp(-div v t), and the pressure and sound speed from it (GADGET-2's
 * predict.c); its wake_bin, like everyone's, starts again from 0. */
static int drift_to(struct run_state *s, struct particle *P, int npart,
                    const struct params *par, long long next)
{
    double dt = tick_time(s, (double)(next - s->TiCurrent)), gamma = par->Gamma;
    unsigned char *active = s->tree.active;
    int *wake_bin = s->tree.wake_bin, n = 0;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(s, P, npart, par, next, dt, gamma, active, wake_bin) reduction(+ : n) \
    schedule(static)
    for (int i = 0; i < npart; i++) {
        struct particle *p = &P[i];
        long long step = bin_ticks(p->TimeBin);
        double tau = tick_time(s, (double)(next - p->TiBegin) - 0.5 * (double)step);
        drift_particle(p, par, dt, tau);
        wake_bin[i] = 0;
        active[i] = p->TiBegin + step == next;
        n += active[i];
        if (!active[i]) {
            p->Density *= exp(-p->DivVel * dt);
            eos_particle(p, gamma);
        }
    }
    return n;
}

/* Rebuild the tree when it is due (the particles move to the tree's order, and so do
 * their marks), refit it otherwise. */
static int update_tree(struct run_state *s, struct particle *P, int npart)
{
    if (s->UpdatesSinceBuild < (long long)(REBUILD_AFTER_UPDATES * npart)) {
        tree_refit(&s->tree, P);
        return 0;
    }
    s->UpdatesSinceBuild = 0;
    if (build_tree(s, P, npart))
        return -1;
    mark_active(s, P, npart);
    return 0;
}

/* Close the steps that end now: the second half kick, and the next step in the bin
 * its criterion and the limiter allow.  Then wake the sleeping particles whose
 * wake_bin an active neighbour raised above their bin (Durier & Dalla Vecchia 2012, as
 * SWIFT's timestep_limiter.h does it): the step is cut short now, the half kick it
 * had for its whole length is taken back and the kick from its beginning to now
 * applied, with the acceleration it had, and the next step begins now in the bin
 * the limiter asks for.  (Giving the woken particles density and force now instead,
 * and the second half kick with them, was tried: in the Sedov blast at 32^3 it took
 * 50% more updates, the wake-ups cascading, for the same energy error, 1.4e-3.)
 * In the same pass: the spread of the bins, and the health of every particle;
 * returns 0, or -1 when the run must stop. */
static int close_steps(struct run_state *s, struct particle *P, int npart,
                       const struct params *par)
{
    const unsigned char *active = s->tree.active;
    const int *wake_bin = s->tree.wake_bin;
    long long lo = TIMEBIN_MAX + 1, hi = 0, woken = 0;
    int collapse = npart, sick = npart;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(s, P, npart, par, active, wake_bin) reduction(+ : woken) \
    reduction(min : lo, collapse, sick) reduction(max : hi) schedule(static)
    for (int i = 0; i < npart; i++) {
        struct particle *p = &P[i];
        if (active[i]) {
            kick_particle(p, par, 0.5 * bin_time(s, p->TimeBin));
            synchronise_particle(p);
            begin_step(s, p, next_bin(p, par, wake_bin[i]));
        } else if (wake_bin[i] > p->TimeBin) {
            double elapsed = tick_time(s, (double)(s->TiCurrent - p->TiBegin));
            kick_particle(p, par, elapsed - 0.5 * bin_time(s, p->TimeBin));
            synchronise_particle(p);
            begin_step(s, p, wake_bin[i]);
            woken++;
        }
        lo = MIN(lo, p->TimeBin);
        hi = MAX(hi, p->TimeBin);
        if (collapsed(s, p->TimeBin) && i < collapse)
            collapse = i;
        if (!healthy(p) && i < sick)
            sick = i;
    }
    s->Woken += woken;
    /* a NaN or a negative entropy also collapses the step: name the cause first */
    return report_unhealthy(s, P, npart, sick) ||
           note_bins(s, P, npart, par, lo, hi, collapse);
}

/* From one output to the next (or until max_seconds have passed), a tick at a time. */
int run_evolve(struct run_state *s, struct particle *P, int npart,
               const struct params *par, double t_end, double max_seconds)
{
    double start = wall_seconds();
    if (s->TiCurrent == TIMEBASE)
        begin_interval(s, P, npart, t_end);
    while (s->TiCurrent < TIMEBASE) {
        long long next = open_steps(s, P, npart, par);
        s->NActive = drift_to(s, P, npart, par, next);
        s->TiCurrent = next;
        s->Time = next == TIMEBASE ? t_end : s->SegmentStart + tick_time(s, (double)next);
        if (update_tree(s, P, npart) || compute_forces(s, P, npart, par))
            return -1;
        s->Step++;
        s->Updates += s->NActive;
        s->UpdatesSinceBuild += s->NActive;
        if (close_steps(s, P, npart, par))
            return -1;
        if (wall_seconds() - start > max_seconds)
            break;
    }
    return 0;
}

#else /* the global step */

static void mark_all_active(struct run_state *s, int npart)
{
    (void)s;
    (void)npart;
}

static int begin_first_steps(struct run_state *s, struct particle *P, int npart,
                             const struct params *par)
{
    s->Dt = global_timestep(P, npart, par);
    return 0;
}

static void resume_timeline(struct run_state *s, struct particle *P, int npart)
{
    (void)s, (void)P, (void)npart;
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

int run_evolve(struct run_state *s, struct particle *P, int npart,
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
        if (build_tree(s, P, npart) || compute_forces(s, P, npart, par))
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
#endif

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
    if (compute_density(P, npart, par, &s->tree, &s->err))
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

/* For the progress line and the tests: the particles updated in the last step, the
 * spread of the time bins and the particles woken so far; -1 with the global step,
 * where every particle is updated in every step. */
void run_time_bins(const struct run_state *s, int *nactive, int *min_bin, int *max_bin,
                   long long *woken)
{
#ifdef INDIVIDUAL_TIMESTEPS
    *nactive = s->NActive;
    *min_bin = s->MinBin;
    *max_bin = s->MaxBin;
    *woken = s->Woken;
#else
    (void)s;
    *nactive = *min_bin = *max_bin = -1;
    *woken = -1;
#endif
}
