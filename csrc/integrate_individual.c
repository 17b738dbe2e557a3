/* integrate_individual.c -- individual time steps (-DINDIVIDUAL_TIMESTEPS): every
 * particle steps in its own time bin on the integer time line of sph.h.  At each tick
 * where some steps end, the particles whose steps end (the active ones) and those they
 * read are drifted there (on demand, drift_to), the active ones get density and force
 * and their second half kick, and begin their next step in the bin their own
 * criterion and the limiter allow (timestep.c); a sleeping particle that an active
 * neighbour needs on a shorter step is woken (Durier & Dalla Vecchia 2012).  An output
 * is a tick where every step ends.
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

/* With -DDRIFT_EVERY_LEAF=1 (for the tests) every leaf is drifted at every tick, not
 * on demand (drift_to): the same bits, if no search reads a leaf it did not drift. */
#ifndef DRIFT_EVERY_LEAF
#define DRIFT_EVERY_LEAF 0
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

/* Where a step begins, from which its drift predicts (drift_from_step_start). */
static void anchor_step(struct particle *p)
{
    for (int d = 0; d < DIM; d++)
        p->PosBegin[d] = p->Pos[d];
    p->HsmlBegin = p->Hsml;
    p->DensityBegin = p->Density;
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
    anchor_step(p);
}

static inline long long step_end(const struct particle *p)
{
    return p->TiBegin + bin_ticks(p->TimeBin);
}

/* Every particle active, none asleep, no limiter's marks yet: for the start's forces
 * and each global step, which then share the global step's density pass (its h
 * iteration, density.c) and the limiter of an interval's last step, whose bins the
 * first steps begin in (final_step; a global step sets it again). */
void mark_all_active(struct run_state *s, int npart)
{
    s->tree.global_steps = 1;
    s->tree.final_step = 1;
    memset(s->tree.active, 1, (size_t)npart);
    memset(s->tree.needed, 0, (size_t)npart);
    memset(s->tree.wake_bin, 0, sizeof(int) * (size_t)npart);
}

/* After a build: the particles whose step ends now, and where each one's ends, in
 * the new order. */
static void mark_active(struct run_state *s, const struct particle *P, int npart)
{
    unsigned char *active = s->tree.active;
    long long *ti_end = s->tree.ti_end, now = s->TiCurrent;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(P, npart, active, ti_end, now) schedule(static)
    for (int i = 0; i < npart; i++) {
        ti_end[i] = step_end(&P[i]);
        active[i] = ti_end[i] == now;
    }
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
    s->tree.global_steps = 0; /* until the next interval's steps are chosen */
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
    for (int i = 0; i < npart; i++) {
        P[i].TiBegin = 0;
        anchor_step(&P[i]);
    }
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

/* Particle i (tree order) drifted to the tree's drift_tick from where its step
 * began: x = x_0 + v (t - t_0), the velocity of the step's first half kick holding for
 * the whole step (kick-drift-kick); h and, for a sleeping particle, rho predicted as
 * h ~ exp(div v (t - t_0) / D), rho ~ exp(-div v (t - t_0)) (GADGET-2's predict.c);
 * v, A (and alpha) by predict_particle.  Drifted from its step's start, not tick by
 * tick, a particle is where it would be whatever ticks it was drifted to before: a
 * sleeping one need be drifted only when an active one reads it.  Stored on the way
 * for the neighbour search and the density pass: its position and h (store_xh), its
 * reach as a sleeper (sleeping_h) and the density pass's input (pack_density_input;
 * sph.h: density_packed). */
static void drift_from_step_start(const struct tree *t, int i, int store)
{
    struct particle *p = &t->P[i];
    double ticks = (double)(t->drift_tick - p->TiBegin), elapsed = t->tick_length * ticks;
    double tau = t->tick_length * (ticks - 0.5 * (double)bin_ticks(p->TimeBin));
    for (int d = 0; d < DIM; d++)
        p->Pos[d] = wrap_position(p->PosBegin[d] + p->Vel[d] * elapsed);
    p->Hsml = p->HsmlBegin * exp(p->DivVel * elapsed / DIM);
    if (!t->active[i])
        p->Density = p->DensityBegin * exp(-p->DivVel * elapsed);
    predict_particle(p, t->par, tau);
    if (store) {
        store_xh(t, i, p);
        t->sleeping_h[i] = t->active[i] ? 0.0 : p->Hsml;
        pack_density_input(&t->density[i], p);
    }
}

static void drift_leaf(const struct tree *t, int leaf)
{
    const struct node *nd = &t->nodes[leaf];
    for (int i = nd->start; i < nd->start + nd->count; i++)
        drift_from_step_start(t, i, 1);
    __atomic_store_n(&t->leaf_stamp[leaf], t->drift_stamp, __ATOMIC_RELEASE);
}

/* A leaf that the neighbour search of some active particle reaches, drifted by the
 * first thread that reaches it while the others wait (the drift is the same whichever
 * thread does it: the same bits for any thread count). */
void drift_leaf_on_demand(const struct tree *t, int leaf)
{
    int idle = 0;
    if (__atomic_compare_exchange_n(&t->leaf_busy[leaf], &idle, 1, 0, __ATOMIC_ACQUIRE,
                                    __ATOMIC_RELAXED)) {
        if (!leaf_current(t, leaf))
            drift_leaf(t, leaf);
        __atomic_store_n(&t->leaf_busy[leaf], 0, __ATOMIC_RELEASE);
        return;
    }
    while (!leaf_current(t, leaf))
        ; /* another thread is drifting it: a leaf of a few particles */
}

/* The leaves that sleep through the present tick drifted to it, so that every
 * particle is at the present time when the ticks stop (at a wall-clock limit, or a
 * stop whose crash file holds the particles); then no leaf is stale. */
static void drift_stale_leaves(struct tree *t)
{
    const struct node *nodes = t->nodes;
    int nnodes = t->nnodes;
#pragma omp parallel for if (t->npart > PARALLEL_MIN) default(none) shared(t, nodes, nnodes) \
    schedule(static)
    for (int k = 0; k < nnodes; k++)
        if (nodes[k].leaf && !leaf_current(t, k))
            drift_leaf(t, k);
    t->lazy_drift = 0;
}

/* Tick `next`: the particles whose step ends there marked active (returns how many),
 * and every particle's wake_bin and mark as a neighbour of an active one (sph.h:
 * is_current) cleared.  When the tree is rebuilt at this tick, every particle is
 * drifted to it (the build then stores their positions); otherwise only the leaves
 * that hold an active particle, the others when the neighbour search reaches them
 * (drift_leaf_on_demand), and a sleeping particle an active one reads gets its
 * pressure and sound speed from its predicted density after the density pass
 * (compute_eos). */
static int drift_to(struct run_state *s, struct particle *P, int npart,
                    const struct params *par, long long next, int rebuild)
{
    struct tree *t = &s->tree;
    unsigned char *active = t->active;
    const long long *ti_end = t->ti_end;
    const struct node *nodes = t->nodes;
    int nnodes = t->nnodes, n = 0;
    t->P = P;
    t->par = par;
    t->drift_tick = next;
    t->drift_stamp++;
    t->tick_length = s->Tick;
    memset(t->wake_bin, 0, sizeof(int) * (size_t)npart);
    memset(t->needed, 0, (size_t)npart);
    if (rebuild) { /* the tree order is about to change: by particle, from P */
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(t, P, npart, next, active) reduction(+ : n) schedule(static)
        for (int i = 0; i < npart; i++) {
            active[i] = step_end(&P[i]) == next;
            n += active[i];
            drift_from_step_start(t, i, 0);
        }
        t->density_packed = 0;
        t->lazy_drift = 0; /* every particle is at the tick */
        return n;
    }
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(t, nodes, nnodes, ti_end, next, active) reduction(+ : n) schedule(static)
    for (int k = 0; k < nnodes; k++) {
        if (!nodes[k].leaf)
            continue;
        int in_leaf = 0;
        for (int i = nodes[k].start; i < nodes[k].start + nodes[k].count; i++) {
            active[i] = ti_end[i] == next;
            in_leaf += active[i];
        }
        n += in_leaf;
        if (in_leaf || DRIFT_EVERY_LEAF)
            drift_leaf(t, k);
    }
    t->density_packed = 1;
    t->lazy_drift = 1; /* the other leaves when they are first read */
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
    tree_refit(&s->tree, !rebuild, s->Time);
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
    long long *ti_end = s->tree.ti_end;
    int moved[TIMEBIN_MAX + 2] = {0}; /* change of each bin's count */
    long long woken = 0;
    int sick = npart, opening = s->TiCurrent < TIMEBASE;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(s, P, npart, par, active, wake_bin, ti_end, opening) \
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
        ti_end[i] = step_end(p);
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
    return assign_bins(s, P, npart, par);
}

/* One tick: the particles drifted to it (on demand), the tree brought to it, the
 * active particles' density and force, their steps closed, and the motion of the
 * leaves drifted noted for the next ticks' boxes.  Returns 0, or -1 when the run must
 * stop. */
static int run_tick(struct run_state *s, struct particle *P, int npart,
                    const struct params *par, double t_end)
{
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
    tree_note_motion(&s->tree, P, s->Time);
    return 0;
}

/* The ticks of an output interval of individual steps; at its end, where every step
 * ends and every particle was active, Dt is the global step's (choose_steps).  When
 * the ticks stop, every particle is at the present time. */
static int run_ticks(struct run_state *s, struct particle *P, int npart,
                     const struct params *par, double t_end, double max_seconds)
{
    double start = wall_seconds();
    int status = 0;
    while (s->TiCurrent < TIMEBASE && status == 0) {
        status = run_tick(s, P, npart, par, t_end);
        if (wall_seconds() - start > max_seconds)
            break;
    }
    drift_stale_leaves(&s->tree);
    if (status)
        return -1;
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
