/* sph.h -- compile-time options, the particle struct, the parameters and the entry
 * points of the C core.
 *
 * The OPT flags of the Makefile arrive here as preprocessor macros.  Exactly one scene
 * flag chooses the dimension; PERIODIC=L makes the box periodic with side L (the
 * Kelvin-Helmholtz scene is periodic in a unit box by itself).  Options that are off
 * cost nothing: REDUCEVISC adds the alpha fields only when it is on, and
 * INDIVIDUAL_TIMESTEPS the time bins.  GSPH replaces the standard pair force by
 * Godunov SPH's (gsph.h), which has no artificial viscosity: REDUCEVISC and AC do not
 * combine with it.  REFRESH_SLEEPERS adds to INDIVIDUAL_TIMESTEPS the h and density of
 * the sleeping neighbours of the active particles at every step (density.c).  IAD
 * replaces the kernel gradients of standard SPH's force by the integral approach's
 * (hydro.c); CULLEN_DEHNEN replaces REDUCEVISC's alpha by Cullen & Dehnen's (2010)
 * switch.  Both need LINEAR_GRADIENTS, each particle's moment matrix and linear-exact
 * velocity gradient (density.c), which GSPH, with gradients of its own, does not take.
 */
#ifndef SPH_H
#define SPH_H

#include <math.h>
#include <stddef.h>

#if (defined(ONE_D_SHOCKTUBE) + defined(TWO_D_KH) + defined(THREE_D_SEDOV)) != 1
#error "exactly one scene flag: ONE_D_SHOCKTUBE, TWO_D_KH or THREE_D_SEDOV"
#endif

#if defined(ONE_D_SHOCKTUBE)
#define DIM 1
#define SCENE_NAME "ONE_D_SHOCKTUBE"
#elif defined(TWO_D_KH)
#define DIM 2
#define SCENE_NAME "TWO_D_KH"
#ifndef PERIODIC
#define PERIODIC 1.0 /* the KH scene lives in a periodic unit box */
#endif
#else
#define DIM 3
#define SCENE_NAME "THREE_D_SEDOV"
#endif

#if defined(GSPH) && (defined(REDUCEVISC) || defined(AC))
#error "GSPH has no artificial viscosity: REDUCEVISC and AC do not combine with it"
#endif
#if defined(CULLEN_DEHNEN) && (defined(REDUCEVISC) || defined(GSPH))
#error "CULLEN_DEHNEN is a viscosity switch: it replaces REDUCEVISC and GSPH has no viscosity"
#endif
#if defined(REDUCEVISC) || defined(CULLEN_DEHNEN)
#define VARIABLE_ALPHA /* each particle carries its own viscosity alpha */
#endif
#if defined(GSPH_ANRS) && !defined(GSPH)
#error "GSPH_ANRS chooses the pair Riemann solver of GSPH: it needs GSPH"
#endif

#if defined(IAD) && defined(GSPH)
#error "IAD replaces the kernel gradients of standard SPH's force; GSPH has its own gradients: IAD does not combine with it"
#endif
#if defined(IAD) || defined(CULLEN_DEHNEN)
#define LINEAR_GRADIENTS
#endif

#if defined(REFRESH_SLEEPERS) && !defined(INDIVIDUAL_TIMESTEPS)
#error "REFRESH_SLEEPERS refreshes the sleeping neighbours of individual time steps: it needs INDIVIDUAL_TIMESTEPS"
#endif

#ifndef OMP
#define OMP 1
#endif

#ifdef PERIODIC
#define BOXSIZE ((double)(PERIODIC))
#ifdef TWO_D_KH
#define BOXMIN 0.0 /* KH box is [0, L)^2 */
#else
#define BOXMIN (-0.5 * BOXSIZE) /* shock tube and Sedov boxes are centred on 0 */
#endif
#endif

#ifdef INDIVIDUAL_TIMESTEPS
/* Individual time steps (issue 15): a particle in time bin b steps dt_max / 2^b, dt_max
 * being DtOutput, the interval between two outputs.  Within an interval time counts in
 * integer ticks, TIMEBASE of them, as SWIFT's timeline.h and GADGET-2's Ti_Current do:
 * a step of bin b is 2^(TIMEBIN_MAX - b) ticks and begins at a multiple of them, so
 * steps meet exactly and every output is a tick where every step ends.  Ticks stay
 * below 2^53, exact in a double. */
#define TIMEBIN_MAX 52
#define TIMEBASE (1LL << TIMEBIN_MAX)
/* No step more than 2^TIMEBIN_LIMIT times a neighbour's (Saitoh & Makino 2009).  Not
 * an OPT flag: tests/test_timesteps.py builds with CFLAGS=-DTIMEBIN_LIMIT=60, which
 * switches the limiter and the wake-ups off, to show what they are for. */
#ifndef TIMEBIN_LIMIT
#define TIMEBIN_LIMIT 2
#endif

static inline long long bin_ticks(long long bin) { return 1LL << (TIMEBIN_MAX - bin); }
#endif

#if defined(GSPH) || defined(LINEAR_GRADIENTS)
/* A symmetric DIM x DIM matrix (GSPH's symmetric velocity gradient
 * (dv_a/dx_b + dv_b/dx_a)/2, the moment matrix's inverse of LINEAR_GRADIENTS) by its
 * distinct components: xx (1-D); xx yy xy (2-D); xx yy zz xy xz yz (3-D). */
#define NSHEAR (DIM * (DIM + 1) / 2)

/* The index of component (a, b) in that order. */
static inline int sym_index(int a, int b)
{
    return a == b ? a : DIM + a + b - 1;
}
#endif

#ifdef LINEAR_GRADIENTS
/* The linear-exact gradient of a field q at particle i (Garcia-Senz, Cabezon &
 * Escartin 2012, eq. 6): grad q = C_i b with b = sum_j (m_j/rho_i)(q_j - q_i)
 * (x_j - x_i) W(r_ij, h_i) and C_i the inverse of the moment matrix
 * tau_i = sum_j (m_j/rho_i)(x_j - x_i)(x_j - x_i)^T W(r_ij, h_i) (density.c):
 * exact for every linear q, whatever the particles' order. */
static inline void linear_gradient(const double C[NSHEAR], const double b[DIM],
                                   double grad[DIM])
{
    for (int a = 0; a < DIM; a++) {
        grad[a] = 0.0;
        for (int c = 0; c < DIM; c++)
            grad[a] += C[sym_index(a, c)] * b[c];
    }
}
#endif

/* One particle.  All fields are 8 bytes so that numpy can mirror the struct; the
 * field table in core.c tells Python the names, offsets and types. */
struct particle {
    double Pos[DIM];
    double Vel[DIM];     /* at the synchronised (kick) time */
    double VelPred[DIM]; /* predicted to the force time, first order */
    double Acc[DIM];
    double Mass;
    double Hsml;               /* kernel support radius h_i */
    double Density;
    double DhsmlDensityFactor; /* grad-h factor f_i, Springel & Hernquist 2002 */
    double Entropy;            /* A = P / rho^gamma at the kick time */
    double EntropyPred;        /* A predicted to the force time */
    double DtEntropy;
    double Pressure;
    double SoundSpeed;
    double DivVel;
    double CurlVel;
    double Balsara;      /* shear switch F_i, Balsara 1995 */
    double MaxSignalVel; /* max_j (c_i + c_j - 3 min(0, w_ij)) */
    double NumNgb;       /* neighbours inside h_i, self included */
#ifdef LINEAR_GRADIENTS
    double GradMatrix[NSHEAR]; /* C_i, the inverse moment matrix (linear_gradient) */
    double VelGrad[DIM * DIM]; /* dv_a/dx_b at [a DIM + b], linear-exact */
#endif
#ifdef REDUCEVISC
    double Alpha;     /* viscosity coefficient, Morris & Monaghan 1997 */
    double AlphaPred;
    double DtAlpha;
#endif
#ifdef CULLEN_DEHNEN
    double Alpha;            /* viscosity coefficient, Cullen & Dehnen 2010 */
    double DivVelLast;       /* tr VelGrad at the particle's last force evaluation */
    double TimeLast;         /* and the time of it */
#endif
#ifdef INDIVIDUAL_TIMESTEPS
    long long TimeBin; /* the step is DtOutput / 2^TimeBin */
    long long TiBegin; /* tick at which the step began */
    /* position, h and density where the step began (a woken particle's where it was
     * woken), from which the drift predicts them (integrate_individual.c:
     * drift_from_step_start); not in the snapshots or restart files, where every step
     * ends */
    double PosBegin[DIM], HsmlBegin, DensityBegin;
#ifdef GSPH
    /* GSPH's gradients (gsph.h) of the particle's last update, which the pairs of its
     * active neighbours read while it sleeps */
    double GradDensity[DIM], GradPressure[DIM], Shear[NSHEAR];
#endif
#endif
    long long ID;
};

/* Run-time parameters (from the parameter file), in code units. */
struct params {
    double Gamma;
#ifndef GSPH
    double ArtBulkViscConst;
#endif
    double CourantFac;
    double Nngb;
#ifdef VARIABLE_ALPHA
    double MinAlpha;
    double ViscDecayLength;
#endif
#ifdef AC
    double ArtBulkCondConst;
#endif
#ifdef INDIVIDUAL_TIMESTEPS
    double DtOutput; /* dt_max, the step of bin 0 */
#endif
};

/* Below this many particles every loop runs serially: with ~1000 particles per
 * thread, starting and joining a parallel region costs about what the loop does
 * (measured on the 1-D shock tube: 2 threads 11% faster in wall time at 2000
 * particles, for twice the CPU time). */
#define PARALLEL_MIN 4096

#define MAX(a, b) ((a) > (b) ? (a) : (b))
#define MIN(a, b) ((a) < (b) ? (a) : (b))

/* max(0, x), exactly, as arithmetic: gcc turns a max() with 0 into a branch around
 * the products that use it, and where x falls either side of 0 at random, as u - 1
 * in the pair loops or the gap between two boxes in the tree walks, such a branch is
 * often mispredicted. */
static inline double positive_part(double x)
{
    return 0.5 * (x + fabs(x));
}

/* Periodic minimum image of a separation: the one place the box wraps. */
static inline double nearest_image(double dx)
{
#ifdef PERIODIC
    if (dx > 0.5 * BOXSIZE)
        dx -= BOXSIZE;
    else if (dx < -0.5 * BOXSIZE)
        dx += BOXSIZE;
#endif
    return dx;
}

/* Put a coordinate back into the periodic box [BOXMIN, BOXMIN + BOXSIZE). */
static inline double wrap_position(double x)
{
#ifdef PERIODIC
    while (x >= BOXMIN + BOXSIZE)
        x -= BOXSIZE;
    while (x < BOXMIN)
        x += BOXSIZE;
#endif
    return x;
}

/* ---- tree.c: 2^D tree over the particles, nodes carry their largest h ---- */
struct node {
    double centre[DIM], half[DIM]; /* bounding box of the node's particles */
    double hmax;             /* largest h of the node's particles */
#ifdef INDIVIDUAL_TIMESTEPS
    double hsleep; /* largest h of its sleeping particles (tree_refit) */
#endif
    int start, count;        /* particle range [start, start + count) */
    int skip;                /* next node in preorder once this subtree is done */
    int leaf;
};

#ifdef INDIVIDUAL_TIMESTEPS
/* A leaf where it was last drifted: its box and largest h then, and how fast its
 * particles move and their h grow from there, for its box and h at a later tick
 * (tree_refit). */
struct leaf_motion {
    double centre[DIM], half[DIM], hmax;
    double vmax;   /* largest |v_d| of its particles */
    double divmax; /* largest div v: h ~ exp(div v t / D) */
    double time;
};
#endif

/* Leaves found near a point or a group (their node indices), and how many particles
 * they hold. */
struct ngb_ranges {
    int n, cap;
    int *leaf;
    int particles;
};

/* A neighbour list: index and squared distance of each neighbour. */
struct ngb_list {
    int n, cap;
    int *idx;
    double *r2;
};

/* What the density loop reads of a neighbour, packed in tree order: it is never
 * written while the loop runs, so threads that read the same neighbours do not
 * contend for the cache lines of the particles being written (density.c). */
struct density_input {
    double Pos[DIM];
    double VelPred[DIM];
    double Mass;
};

static inline void pack_density_input(struct density_input *in, const struct particle *p)
{
    for (int d = 0; d < DIM; d++) {
        in->Pos[d] = p->Pos[d];
        in->VelPred[d] = p->VelPred[d];
    }
    in->Mass = p->Mass;
}

/* What the force loop reads of a particle, packed in tree order so that the
 * neighbours of a particle are a few cache lines, with the per-particle divisions
 * done once (hydro.c, gsph.h). */
struct hydro_input {
    double Pos[DIM];
    double VelPred[DIM];
    double Hinv;     /* 1 / h */
    double DwNorm;   /* dW/dr = DwNorm w'(r/h) */
#ifdef IAD
    double GradMatrixW[NSHEAR]; /* C KERNEL_NORM / h^D: A_ij = GradMatrixW (x_j - x_i) w */
#endif
#ifdef GSPH
    double ForceNorm;    /* f DwNorm */
    double Volume;       /* 1 / rho */
    double VolumeSpread; /* l^2 of the specific-volume interpolation */
    double GradDensity[DIM], GradPressure[DIM], Shear[NSHEAR];
#else
    double PresTerm; /* f P / rho^2 (IAD: P / rho^2) */
#endif
    double Density;
    double SoundSpeed;
#ifndef GSPH
    double Balsara;
#endif
    double Mass;
#ifdef VARIABLE_ALPHA
    double AlphaPred; /* REDUCEVISC: predicted; CULLEN_DEHNEN: that of the last update */
#endif
#if defined(AC) || defined(GSPH)
    double Pressure;
#endif
#ifdef INDIVIDUAL_TIMESTEPS
    long long TimeBin;
#endif
};

/* A thread's buffers, kept between steps so that no step allocates. */
struct ngb_work {
    struct ngb_ranges group;  /* leaves near the current group */
    struct ngb_ranges single; /* leaves near one particle (re-gathers) */
    struct ngb_list list;
    int gather_last; /* the last particle whose gather list this thread stored */
    char pad[64]; /* the counts above change all the time: keep each thread's on
                     cache lines of their own, or the threads slow each other down */
};

/* Nodes in preorder: the top of the tree, or the subtrees one thread built (tree.c). */
struct node_buffer {
    struct node *nodes;
    int n, cap;
};

/* A subtree left for a thread while the top of the tree is built. */
struct subtree_job {
    int start, count, depth;
    double centre[DIM], half;
    int worker, first, nnodes; /* where it was built */
};

struct tree {
    struct node *nodes;
    int nnodes, maxnodes;
    int *groups; /* nodes of at most GROUP_SIZE particles whose parent has more,
                    in Morton order: the loops walk the tree once per group */
    int ngroups;
    /* scratch of the build: the top of the tree, with a placeholder node for each
     * subtree left to the threads, and each thread's subtrees */
    struct node_buffer top, *parts;
    struct subtree_job *jobs;
    int njobs, maxjobs;
    int *final; /* final index of each top node */
    int final_cap;
    double *xh;  /* positions and h in tree order, as DIM + 1 arrays (XH, store_xh) */
    int *order;  /* scratch: particle permutation */
    int npart;
    struct ngb_work *work; /* one per thread */
    int nwork;
    /* The density pass keeps each particle's gather list (j != i with r_ij < h_i, in
     * tree order) for the force pass, which adds the one-sided part of the transposed
     * lists (the i that have j inside their h but are outside h_j) instead of walking
     * the tree again.  Room for gather_cap entries per particle, but each thread packs
     * its lists one after the other (ngb_gather_slot), so only the pages the lists
     * fill are ever touched. */
    int *gather, *ngather;  /* gather[gather_start[i] + k], k < ngather[i] */
    size_t *gather_start;
    int gather_cap;
    int gather_ok;            /* 0 when a list overflowed: the force walks the tree */
    int *scatter_start, *scatter; /* the transpose, compressed rows */
    int *scatter_count;           /* scratch: per-thread counts for the transpose */
    int scatter_cap;
    /* scratch, one buffer for three uses in turn: the particles' reordering in
     * tree_build, the density loop's input, the force loop's input */
    struct density_input *density;
    struct hydro_input *hydro; /* the same memory as density */
    int density_packed; /* density holds every particle's input already: the drift of
                           the individual steps packs it as it passes (tree_build and
                           the force pass's packing overwrite it) */
    int h_guessed; /* the start's density pass: h is the initial conditions' guess, not
                      a prediction (density.c: newton_sums) */
#ifdef INDIVIDUAL_TIMESTEPS
    unsigned char *active; /* particles whose step ends now: density and force for them */
    int *wake_bin; /* the least bin the limiter allows each particle's next step: a
                      maximum that the force pass raises from both sides of a pair
                      (timestep.c); in tree order, beside `active` */
    /* The active particles in tree order (tree_list_active): the rows of the force
     * pass, whose one-sided lists the transpose makes among them alone.  Sleeping
     * particles keep no lists: an active particle's density pass stores, after its
     * gather list, its nsleeping[i] sleeping neighbours j with h_i <= r_ij < h_j, whose
     * h does not change in the pass. */
    int *active_list, nactive;
    /* the sleeping particles an active one reads in this step, marked by the density
     * pass (is_current below), cleared by the drift to the next tick */
    unsigned char *needed;
    int *active_rank; /* row of each particle in active_list, -1 when it sleeps */
    int *nsleeping;
    double *sleeping_h; /* h of each sleeping particle, 0 for an active one (REACH_SLEEPING,
                           tree_refit) */
    /* Drift on demand (integrate_individual.c): at a tick only the leaves that hold an
     * active particle are drifted, and the others when the neighbour search first
     * collects them (ngb_collect: drift_leaf_on_demand), as SWIFT drifts its cells.
     * Until then a leaf's box and h are those it had when last drifted, widened by
     * how far its particles can have moved since (struct leaf_motion, tree_refit). */
    int lazy_drift;          /* some leaf may be stale: a tick that drifts on demand */
    long long drift_stamp;   /* counts the ticks: a leaf is current when ... */
    long long *leaf_stamp;   /* ... its stamp (per node) is drift_stamp */
    int *leaf_busy;          /* per node: a thread is drifting the leaf */
    struct leaf_motion *motion; /* per node */
    long long *ti_end;       /* tick at which each particle's step ends, tree order */
    long long drift_tick;    /* the tick the particles are drifted to */
    double tick_length;      /* seconds of a tick */
    struct particle *P;      /* the particles, and the parameters, for the drift */
    const struct params *par;
    /* an output interval of global steps (integrate_individual.c): every particle is
     * active, and the density pass searches and sums as the global step's does; the
     * limiter's bins are needed from its last step only (final_step) */
    int global_steps;
#endif
    int final_step; /* the global step that lands on the output time (integrate.c; read
                       by the individual steps' limiter, limiting below) */
};

/* t->xh holds, in tree order, DIM arrays of coordinates and one of h (SoA), which the
 * neighbour search reads: coordinate d of particle j is xh[d * npart + j], its h is
 * xh[DIM * npart + j]. */
#define XH(t, d, j) ((t)->xh[(size_t)(d) * (t)->npart + (j)])

/* (t->xh is the tree's array, not its structure: the drift on demand stores into it
 * while the threads search the tree) */
static inline void store_xh(const struct tree *t, int i, const struct particle *p)
{
    for (int d = 0; d < DIM; d++)
        XH(t, d, i) = p->Pos[d];
    XH(t, DIM, i) = p->Hsml;
}

/* The rows of the force lists: every particle with the global step, the active ones
 * with individual steps.  row_particle(t, k) is row k's particle, row_of(t, i) the
 * row of particle i (-1 when it has none). */
static inline int force_rows(const struct tree *t)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return t->nactive;
#else
    return t->npart;
#endif
}

static inline int row_particle(const struct tree *t, int k)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return t->active_list[k];
#else
    (void)t;
    return k;
#endif
}

static inline int row_of(const struct tree *t, int i)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return t->active_rank[i];
#else
    (void)t;
    return i;
#endif
}

/* How many neighbours particle i's slot of t->gather holds: its gather list, and with
 * individual steps its sleeping one-sided neighbours after it. */
static inline int stored_neighbours(const struct tree *t, int i)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return t->ngather[i] + t->nsleeping[i];
#else
    return t->ngather[i];
#endif
}

/* The particles a loop is for, marked in tree order: with the global step (also in an
 * interval of global steps of the individual steps) every particle (no marks, NULL);
 * with individual steps the active ones (t->active) or, in
 * the second density pass, the sleeping neighbours it refreshes (t->needed, density.c). */
static inline const unsigned char *active_marks(const struct tree *t)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return t->global_steps ? NULL : t->active;
#else
    (void)t;
    return NULL;
#endif
}

static inline int is_marked(const unsigned char *marks, int i)
{
    return !marks || marks[i];
}

/* Whether particle i takes part in the present step, updated or read by an updated
 * one: every particle in a global step; with individual steps the active ones and
 * their sleeping force neighbours, marked by the density pass (struct tree: needed).
 * Only these are brought to the present: equation of state, h in the tree, packed
 * force input. */
static inline int is_current(const struct tree *t, int i)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return t->global_steps || t->active[i] || t->needed[i];
#else
    (void)t;
    (void)i;
    return 1;
#endif
}

/* Whether any particle of a group is marked. */
static inline int group_has_marked(const unsigned char *marks, const struct node *group)
{
    if (!marks)
        return 1;
    for (int i = group->start; i < group->start + group->count; i++)
        if (marks[i])
            return 1;
    return 0;
}

/* Which particles j a neighbour search finds besides those within its radius of the
 * point: none (gather), those whose own h reaches the point, r < h_j (scatter), or the
 * sleeping ones among those (REACH_SLEEPING, the individual steps' density pass: an
 * active particle keeps its sleeping scatter neighbours in its list, density.c, and
 * the active ones find it themselves, through the transpose, tree.c). */
enum reach { REACH_GATHER, REACH_SCATTER, REACH_SLEEPING };

int tree_alloc(struct tree *t, int npart);
void tree_free(struct tree *t);
int tree_build(struct tree *t, struct particle *P, int npart);
void marked_bounds(const struct tree *t, const unsigned char *marks, const struct node *group,
                   double centre[DIM], double half[DIM], double *hmax);
void tree_update_h(struct tree *t, const struct particle *P, int walk);
#ifdef INDIVIDUAL_TIMESTEPS
void tree_refit(struct tree *t, int boxes, double time);
void tree_note_motion(struct tree *t, const struct particle *P, double time);
void tree_list_active(struct tree *t);
/* integrate_individual.c: the leaf's particles drifted to the present tick */
void drift_leaf_on_demand(const struct tree *t, int leaf);
#endif

/* Whether a leaf's particles are at the present time: always, but in the ticks of
 * individual steps, where its drift (on demand, perhaps on another thread) stores its
 * stamp last. */
static inline int leaf_current(const struct tree *t, int leaf)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return !t->lazy_drift ||
           __atomic_load_n(&t->leaf_stamp[leaf], __ATOMIC_ACQUIRE) == t->drift_stamp;
#else
    (void)t;
    (void)leaf;
    return 1;
#endif
}

struct ngb_work *ngb_thread_work(const struct tree *t);
int ngb_collect(const struct tree *t, const double centre[DIM], const double half[DIM],
                double radius, enum reach reach, struct ngb_ranges *ranges);
int ngb_select(const struct tree *t, const struct ngb_ranges *ranges, const double pos[DIM],
               double radius, enum reach reach, struct ngb_list *list);
int ngb_gather(const struct tree *t, const double pos[DIM], double radius, enum reach reach,
               struct ngb_ranges *ranges, struct ngb_list *list);
int ngb_reserve_gather(struct tree *t, int cap);
int *ngb_gather_slot(struct tree *t, int i);
int ngb_transpose(struct tree *t);

/* ---- density.c ---- */
struct run_error;
int compute_density(struct particle *P, int npart, const struct params *par,
                    struct tree *t, struct run_error *err);
void compute_eos(struct particle *P, int npart, const struct params *par,
                 const struct tree *t);
void eos_particle(struct particle *p, double gamma);

/* ---- hydro.c ---- */
int compute_hydro_force(struct particle *P, int npart, const struct params *par,
                         const struct tree *t);
#ifdef CULLEN_DEHNEN
void update_viscosity_switch(struct particle *P, int npart, const struct params *par,
                             const struct tree *t, double time, int first);
#endif

/* ---- timestep.c ---- */
double particle_timestep(const struct particle *p, const struct params *par);
double global_timestep(const struct particle *P, int npart, const struct params *par);
#ifdef INDIVIDUAL_TIMESTEPS
long long timestep_bin(double dt, const struct params *par);
void limit_neighbours(const struct tree *t, const struct particle *P, int i,
                      const int *ngb, int n, const int *more, int m,
                      const struct params *par);
#else
/* The global step needs no limiter. */
static inline void limit_neighbours(const struct tree *t, const struct particle *P, int i,
                                    const int *ngb, int n, const int *more, int m,
                                    const struct params *par)
{
    (void)t, (void)P, (void)i, (void)ngb, (void)n, (void)more, (void)m, (void)par;
}
#endif

/* Whether this force pass sets the limiter's bins: with individual steps, but in an
 * interval of global steps only in its last step, whose bins the next interval
 * begins with (in the shock tube at Ngrid 4000 the limiter of the other steps took 6%
 * of the instructions). */
static inline int limiting(const struct tree *t)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return !t->global_steps || t->final_step;
#else
    (void)t;
    return 0;
#endif
}

/* ---- integrate.c: kick-drift-kick leapfrog between outputs, and what the individual
 * time steps share with it; integrate_individual.c: the individual time steps ---- */
#define ERRMSG_LEN 2048
struct run_error {
    int code; /* 0: fine */
    int particle;
    char msg[ERRMSG_LEN];
};

enum run_error_code {
    RUN_OK = 0,
    RUN_NO_MEMORY = 1,
    RUN_H_NOT_CONVERGED = 2,
    RUN_UNPHYSICAL = 3,
    RUN_TIMESTEP_COLLAPSE = 4,
};

struct run_state {
    double Time;
    double Dt;    /* time step the last force computation allows (individual steps:
                     the shortest) */
    double DtMin; /* a step below this is a collapse: the run stops */
    long long Step;
    long long Updates; /* particle updates (density and force) in the steps so far */
#ifdef INDIVIDUAL_TIMESTEPS
    double SegmentStart, SegmentLength; /* the output interval: ticks 0 .. TIMEBASE */
    double Tick;                        /* SegmentLength / TIMEBASE */
    long long TiCurrent;
    long long TiNext;             /* the next tick at which a step ends */
    long long UpdatesSinceBuild;  /* since the tree was last built */
    int NActive;                  /* particles updated in the last step */
    long long Woken;              /* particles the limiter woke, since the start */
    int MinBin, MaxBin;           /* the spread of the time bins */
    int BinCount[TIMEBIN_MAX + 2]; /* particles in each bin (TIMEBIN_MAX + 1: none fits) */
#endif
    struct tree tree;
    struct run_error err;
};

/* What the Entropy field holds when a run starts. */
enum initial_entropy { ENTROPY_GIVEN = 0, ENTROPY_FROM_U = 1, ENTROPY_FROM_P = 2 };

int run_init(struct run_state *s, struct particle *P, int npart, const struct params *par,
             double time, int initial_entropy);
int run_resume(struct run_state *s, struct particle *P, int npart, double time,
               long long step, double dt, long long updates);
int run_evolve(struct run_state *s, struct particle *P, int npart,
               const struct params *par, double t_end, double max_seconds);
/* the global step's loop (integrate.c), which the individual steps also take */
int run_global_steps(struct run_state *s, struct particle *P, int npart,
                     const struct params *par, double t_end, double max_seconds);
void run_free(struct run_state *s);
void run_time_bins(const struct run_state *s, int *nactive, int *min_bin, int *max_bin,
                   long long *woken);

/* Defined by each integrator (integrate.c for the global step, integrate_individual.c
 * for individual steps), for run_init and run_resume. */
void mark_all_active(struct run_state *s, int npart); /* for the start's forces */
int begin_first_steps(struct run_state *s, struct particle *P, int npart,
                      const struct params *par); /* the first step, from those forces */
void resume_timeline(struct run_state *s, struct particle *P, int npart); /* restarts */

/* integrate.c, shared by both integrators: one definition each. */
double wall_seconds(void); /* monotonic clock, for max_seconds */
/* kick v, A (and alpha) by dt of their rates */
void kick_particle(struct particle *p, const struct params *par, double dt);
/* predict v, A (and alpha) to tau after the middle of the particle's step */
void predict_particle(struct particle *p, const struct params *par, double tau);
/* drift by dt and predict to tau */
void drift_particle(struct particle *p, const struct params *par, double dt, double tau);
void synchronise_particle(struct particle *p); /* predicted = kicked, after a kick */
int build_tree(struct run_state *s, struct particle *P, int npart); /* P in tree order */
int compute_forces(struct run_state *s, struct particle *P, int npart,
                   const struct params *par); /* density and force of the active ones */
int healthy(const struct particle *p); /* finite, rho > 0, A > 0 */
/* The stops of a run, with the message and its likely fix; each returns -1, and
 * report_unhealthy 0 when bad == npart (no particle is unhealthy). */
int report_unhealthy(struct run_state *s, const struct particle *P, int npart, int bad);
int fail_collapse(struct run_state *s, double dt);

/* ---- output.c: snapshot rows as text ---- */
#define ROW_VALUE_WIDTH 25 /* "%.17g" of a double: at most 24 characters, and one more */
size_t format_rows(const double *data, int nrow, int ncol, char *buf);
size_t format_rows_capacity(int nrow, int ncol);

/* ---- core.c: what Python needs to know about this build ---- */
const char *build_options(void);
int build_dimension(void);
double build_boxsize(void); /* 0 if not periodic */
double build_boxmin(void);
int build_timebin_max(void); /* the shortest bin; -1 without individual steps */
int set_param(struct params *par, const char *name, double value);
int particle_field_count(void);
const char *particle_field_name(int k);
size_t particle_field_offset(int k);
int particle_field_length(int k);
int particle_field_integer(int k);
size_t particle_size(void);
void set_default_threads(void);
int get_max_threads(void);

#endif /* SPH_H */
