/* integrate_individual.c -- individual time steps (-DINDIVIDUAL_TIMESTEPS): every
 * particle steps in its own time bin on the integer time line of sph.h.  At each tick
 * where some steps end, all particles are drifted there, the ones whose steps end (the
 * active ones) get density and force and their second half kick, and begin their next
 * step in the bin their own criterion and the limiter allow (timestep.c); a sleeping
 * particle that an active neighbour needs on a shorter step is woken (Durier & Dalla
 * Vecchia 2012).  An output is a tick where every step ends.
 *
 * There the next output interval's steps are chosen: the global step's (integrate.c)
 * when it would update no more particles than the bins the particles begin it in
 * (choose_steps), as in the shock tube, where every particle's step is near the
 * shortest and the bins, powers of 2 below each, take more updates than the global
 * step; such an interval is the global step's run bit for bit.
 *
 * Here are the individual steps' run_evolve and run_time_bins, and the hooks that
 * run_init and run_resume call (sph.h); the kick, the drift, the force pass, the
 * global step's loop and the health checks are shared from integrate.c.  Without the
 * flag this file compiles to nothing but its headers' declarations.
 */
#include <math.h>
#include <string.h>

#include "sph.h"

#ifdef INDIVIDUAL_TIMESTEPS

/* The particles are rebuilt into a tree at the first step of every output interval
 * and after as many particle updates as there are particles; in between the tree is
 * refitted (tree.c). */
#define REBUILD_AFTER_UPDATES 1.0 /* times the number of particles */

/* An output interval takes global steps when they would update at most this many
 * times as many particles as the individual steps (choose_steps).  An individual
 * update costs 1.0-2.2 global ones (docs/performance.md); 1 takes the global steps only
 * where they do no more work, and 0 (-DINDIVIDUAL_UPDATE_PRICE=0, for the tests)
 * never. */
#ifndef INDIVIDUAL_UPDATE_PRICE
#define INDIVIDUAL_UPDATE_PRICE 1.0
#endif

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

/* Every particle active, none asleep, no limiter's marks yet: for the start's forces
 * and each global step. */
void mark_all_active(struct run_state *s, int npart)
{
    memset(s->tree.active, 1, (size_t)npart);
    memset(s->tree.needed, 0, (size_t)npart);
    memset(s->tree.wake_bin, 0, sizeof(int) * (size_t)npart);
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

/* The next tick at which a step ends: a step of bin b began at a multiple of its
 * length, so the one running now ends at the first multiple after now. */
static long long next_step_end(const struct run_state *s)
{
    long long next = TIMEBASE;
    for (int b = 0; b <= TIMEBIN_MAX; b++)
        if (s->BinCount[b])
            next = MIN(next, (s->TiCurrent / bin_ticks(b) + 1) * bin_ticks(b));
    return next;
}

/* The particles in each bin, 0 .. TIMEBIN_MAX + 1 (a step too short for any bin,
 * begin_step; a restart file's bins are checked by sph.run). */
static void count_bins(struct run_state *s, const struct particle *P, int npart)
{
    memset(s->BinCount, 0, sizeof(s->BinCount));
    for (int i = 0; i < npart; i++)
        s->BinCount[P[i].TimeBin]++;
}

/* The spread lo..hi of the occupied bins, from the counts. */
static void bin_spread(const struct run_state *s, int *lo, int *hi)
{
    *lo = TIMEBIN_MAX + 1;
    *hi = 0;
    for (int b = 0; b <= TIMEBIN_MAX + 1; b++)
        if (s->BinCount[b]) {
            *lo = MIN(*lo, b);
            *hi = b;
        }
}

/* The spread of the bins and the shortest step; or the stop of a collapsed step, of
 * the first particle (in tree order) in a collapsed bin. */
static int note_bins(struct run_state *s, const struct particle *P, int npart,
                     const struct params *par)
{
    int lo, hi;
    bin_spread(s, &lo, &hi);
    if (collapsed(s, hi)) { /* a longer bin collapses only if a shorter one does */
        int bad = 0;
        while (bad < npart - 1 && !collapsed(s, P[bad].TimeBin))
            bad++;
        return fail_collapse(s, particle_timestep(&P[bad], par));
    }
    s->MinBin = lo;
    s->MaxBin = hi;
    s->Dt = bin_time(s, hi);
    return 0;
}

/* Every particle begins a step in the bin its criterion and the limiter (from the
 * force pass just done, where every particle was active) allow, at a tick where an
 * output interval ends, so that the first one begins there (begin_interval): at the
 * start and after an interval of global steps.  Dt is then the global step's
 * (choose_steps). */
static int assign_bins(struct run_state *s, struct particle *P, int npart,
                       const struct params *par)
{
    set_interval(s, s->Time, par->DtOutput);
    s->TiCurrent = TIMEBASE;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(s, P, npart, par) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        begin_step(s, &P[i], next_bin(&P[i], par, s->tree.wake_bin[i]));
    count_bins(s, P, npart);
    if (note_bins(s, P, npart, par))
        return -1;
    s->Dt = global_timestep(P, npart, par);
    return 0;
}

int begin_first_steps(struct run_state *s, struct particle *P, int npart,
                      const struct params *par)
{
    s->Woken = 0;
    return assign_bins(s, P, npart, par);
}

/* A restart begins at an output, where every step ends: the bins come with the state. */
void resume_timeline(struct run_state *s, struct particle *P, int npart)
{
    set_interval(s, s->Time, 0.0); /* the next output interval's, in begin_interval */
    s->TiCurrent = TIMEBASE;
    s->NActive = 0;
    s->Woken = 0;
    for (int i = 0; i < npart; i++)
        P[i].TiBegin = TIMEBASE;
    count_bins(s, P, npart);
    bin_spread(s, &s->MinBin, &s->MaxBin);
}

/* A new output interval of individual steps, ticks 0 .. TIMEBASE up to t_end; every
 * step begins at its tick 0, and the tree is rebuilt at its first step. */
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

/* The first half kick of a step that begins now. */
static inline void open_step(const struct run_state *s, struct particle *p,
                             const struct params *par)
{
    if (p->TiBegin == s->TiCurrent)
        kick_particle(p, par, 0.5 * bin_time(s, p->TimeBin));
}

/* The steps that begin with an output interval (every particle's); the next tick at
 * which a step ends.  Within the interval close_steps opens the steps it begins. */
static void open_steps(struct run_state *s, struct particle *P, int npart,
                       const struct params *par)
{
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(s, P, npart, par) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        open_step(s, &P[i], par);
    s->TiNext = next_step_end(s);
}

/* Every particle drifted to tick `next`, so that an active particle sees each
 * neighbour where it is then, and marked active if its step ends there (returns how
 * many).  A particle that sleeps through `next` predicts its density too,
 * rho ~ exp(-div v t) (GADGET-2's predict.c), and, if an active particle reads it,
 * its pressure and sound speed from that after the density pass (compute_eos); its
 * wake_bin and its mark as a neighbour of an active one (sph.h: is_current), like
 * everyone's, start again from 0.  Unless the tree is rebuilt at this tick (which
 * writes them from the new order), the tree's positions and h (store_xh, for its
 * refit) and the density pass's input (sph.h: density_packed) are written on the
 * way, which saves those a sweep over all particles. */
static int drift_to(struct run_state *s, struct particle *P, int npart,
                    const struct params *par, long long next, int rebuild)
{
    double dt = tick_time(s, (double)(next - s->TiCurrent));
    unsigned char *active = s->tree.active;
    unsigned char *needed = s->tree.needed;
    int *wake_bin = s->tree.wake_bin, n = 0;
    struct density_input *in = s->tree.density;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(s, P, npart, par, next, dt, active, wake_bin, needed, in, rebuild) \
    reduction(+ : n) \
    schedule(static)
    for (int i = 0; i < npart; i++) {
        struct particle *p = &P[i];
        long long step = bin_ticks(p->TimeBin);
        double tau = tick_time(s, (double)(next - p->TiBegin) - 0.5 * (double)step);
        drift_particle(p, par, dt, tau);
        wake_bin[i] = 0;
        needed[i] = 0;
        active[i] = p->TiBegin + step == next;
        n += active[i];
        if (!active[i])
            p->Density *= exp(-p->DivVel * dt);
        if (!rebuild) {
            store_xh(&s->tree, i, p);
            pack_density_input(&in[i], p);
        }
    }
    s->tree.density_packed = !rebuild;
    return n;
}

static inline int rebuild_due(const struct run_state *s, int npart)
{
    return s->UpdatesSinceBuild >= (long long)(REBUILD_AFTER_UPDATES * npart);
}

/* Rebuild the tree when it is due (the particles move to the tree's order, and so do
 * their marks), refit it otherwise; either way the sleeping particles' reach, for the
 * density pass (tree_refit). */
static int update_tree(struct run_state *s, struct particle *P, int npart, int rebuild)
{
    if (rebuild) {
        s->UpdatesSinceBuild = 0;
        if (build_tree(s, P, npart))
            return -1;
        mark_active(s, P, npart);
    }
    tree_refit(&s->tree, !rebuild);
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
 * In the same pass: the health of these particles (a sleeping one was checked when
 * its step began, and its drift keeps it finite, its density and entropy positive),
 * the bins' counts, and, unless an output interval ends now, the first half kick of
 * the steps that begin (open_step).  Only the particles whose step ends or that an
 * active neighbour marked (wake_bin > 0) are read, not all: the next tick and the
 * spread of the bins come from the counts.  Returns 0, or -1 when the run must stop. */
static int close_steps(struct run_state *s, struct particle *P, int npart,
                       const struct params *par)
{
    const unsigned char *active = s->tree.active;
    const int *wake_bin = s->tree.wake_bin;
    int moved[TIMEBIN_MAX + 2] = {0}; /* change of each bin's count */
    long long woken = 0;
    int sick = npart, opening = s->TiCurrent < TIMEBASE;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(s, P, npart, par, active, wake_bin, opening) \
    reduction(+ : woken, moved[:TIMEBIN_MAX + 2]) reduction(min : sick) schedule(static)
    for (int i = 0; i < npart; i++) {
        if (!active[i] && wake_bin[i] <= 0)
            continue; /* asleep, and no neighbour's step ended near it */
        struct particle *p = &P[i];
        int bin = p->TimeBin;
        if (active[i]) {
            kick_particle(p, par, 0.5 * bin_time(s, bin));
            synchronise_particle(p);
            begin_step(s, p, next_bin(p, par, wake_bin[i]));
        } else if (wake_bin[i] > bin) {
            double elapsed = tick_time(s, (double)(s->TiCurrent - p->TiBegin));
            kick_particle(p, par, elapsed - 0.5 * bin_time(s, bin));
            synchronise_particle(p);
            begin_step(s, p, wake_bin[i]);
            woken++;
        } else {
            continue;
        }
        moved[bin]--;
        moved[p->TimeBin]++;
        if (!healthy(p) && i < sick)
            sick = i;
        if (opening)
            open_step(s, p, par);
    }
    s->Woken += woken;
    for (int b = 0; b <= TIMEBIN_MAX + 1; b++)
        s->BinCount[b] += moved[b];
    s->TiNext = next_step_end(s);
    /* a NaN or a negative entropy also collapses the step: name the cause first */
    return report_unhealthy(s, P, npart, sick) || note_bins(s, P, npart, par);
}

/* Whether the output interval of `length` that begins now takes global steps: when
 * they would update no more particles than the individual steps in the bins they
 * begin it in, sum_b 2^b BinCount[b], times INDIVIDUAL_UPDATE_PRICE.  In the shock
 * tube nearly every particle's step is near the shortest, and its bin, a power of 2
 * below it, takes more updates than the global step (4.75e6 against 4.28e6 at Ngrid
 * 4000).  Only what a restart file holds decides, the bins and Dt (at an output the
 * global step's): the same choice after a restart. */
static int choose_steps(const struct run_state *s, int npart, double length)
{
    double individual = 0.0;
    for (int b = 0; b <= TIMEBIN_MAX; b++)
        individual += ldexp((double)s->BinCount[b], b);
    return (double)npart * ceil(length / s->Dt) <= INDIVIDUAL_UPDATE_PRICE * individual;
}

/* An output interval of global steps begins: every particle is in bin 0 during it, so
 * that the limiter of its last step reads no bin of the last interval (as at the
 * start, run_init). */
static void begin_global_interval(struct run_state *s, struct particle *P, int npart)
{
    s->TiCurrent = 0; /* the interval has begun */
    s->NActive = npart;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(P, npart) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        P[i].TimeBin = 0;
}

/* An output interval of global steps (integrate.c), every particle active; at its end
 * the bins of the next interval, as at the start. */
static int run_global_interval(struct run_state *s, struct particle *P, int npart,
                               const struct params *par, double t_end, double max_seconds)
{
    if (run_global_steps(s, P, npart, par, t_end, max_seconds))
        return -1;
    if (s->Time < t_end)
        return 0; /* max_seconds passed: the interval goes on at the next call */
    s->tree.global_steps = 0;
    return assign_bins(s, P, npart, par);
}

/* The ticks of an output interval of individual steps; at its end, where every step
 * ends and every particle was active, Dt is the global step's (choose_steps). */
static int run_ticks(struct run_state *s, struct particle *P, int npart,
                     const struct params *par, double t_end, double max_seconds)
{
    double start = wall_seconds();
    while (s->TiCurrent < TIMEBASE) {
        long long next = s->TiNext;
        int rebuild = rebuild_due(s, npart);
        s->NActive = drift_to(s, P, npart, par, next, rebuild);
        s->TiCurrent = next;
        s->Time = next == TIMEBASE ? t_end : s->SegmentStart + tick_time(s, (double)next);
        if (update_tree(s, P, npart, rebuild) || compute_forces(s, P, npart, par))
            return -1;
        s->Step++;
        s->Updates += s->NActive;
        s->UpdatesSinceBuild += s->NActive;
        if (close_steps(s, P, npart, par))
            return -1;
        if (wall_seconds() - start > max_seconds)
            break;
    }
    if (s->TiCurrent == TIMEBASE)
        s->Dt = global_timestep(P, npart, par);
    return 0;
}

/* From one output to the next (or until max_seconds have passed): at an output, where
 * every step ends, the next interval's steps are chosen, global or individual. */
int run_evolve(struct run_state *s, struct particle *P, int npart,
               const struct params *par, double t_end, double max_seconds)
{
    if (s->TiCurrent == TIMEBASE) {
        s->tree.global_steps = choose_steps(s, npart, t_end - s->Time);
        if (s->tree.global_steps) {
            begin_global_interval(s, P, npart);
        } else {
            begin_interval(s, P, npart, t_end);
            open_steps(s, P, npart, par);
        }
    }
    if (s->tree.global_steps)
        return run_global_interval(s, P, npart, par, t_end, max_seconds);
    return run_ticks(s, P, npart, par, t_end, max_seconds);
}

/* For the progress line and the tests: the particles updated in the last step, the
 * spread of the time bins and the particles woken so far. */
void run_time_bins(const struct run_state *s, int *nactive, int *min_bin, int *max_bin,
                   long long *woken)
{
    *nactive = s->NActive;
    *min_bin = s->MinBin;
    *max_bin = s->MaxBin;
    *woken = s->Woken;
}

#endif /* INDIVIDUAL_TIMESTEPS */
