/* tree.c -- a 2^D tree (binary, quad or oct by dimension) over the particles, and the
 * neighbour search on it.
 *
 * The tree is built by recursive subdivision of the bounding cube, the top serially
 * and the subtrees below it by the threads, assembled into one preorder: a node's
 * first child is the next node and `skip` is the node after its subtree, which makes
 * the walk stackless (as in GADGET-2's forcetree.c).
 * After the build the particles are permuted into the tree's leaf order: that is the
 * Morton (Z-order) space-filling curve, so neighbours are near in memory.
 *
 * Each node carries the bounding box of its particles and their largest h, so one walk
 * finds both gather (r < h_i) and scatter (r < h_j) neighbours.  The loops walk the
 * tree once per group (a node of at most GROUP_SIZE particles) to collect the leaves
 * near it, and then pick each particle's neighbours out of those leaves, skipping
 * the leaves out of its reach, reading positions and h from arrays in tree order.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "sph.h"

#define LEAF_SIZE 12   /* particles per leaf: the unit of the per-particle box test */
#define GROUP_SIZE 16 /* particles per group: the unit of one tree walk */
#define MAX_DEPTH 60
#define NCHILD (1 << DIM)
/* The packed inputs of the density and force loops share one buffer (each is dead
 * once the next is packed), which the reordering of tree_build uses before them. */
#define PACKED_SIZE MAX(sizeof(struct density_input), sizeof(struct hydro_input))

int tree_alloc(struct tree *t, int npart)
{
    memset(t, 0, sizeof(*t));
    t->npart = npart;
    t->maxnodes = 2 * npart + 16;
#ifdef _OPENMP
    t->nwork = omp_get_max_threads();
#else
    t->nwork = 1;
#endif
    t->nodes = malloc(sizeof(struct node) * (size_t)t->maxnodes);
    t->groups = malloc(sizeof(int) * (size_t)(npart + 1));
    t->xh = malloc(sizeof(double) * (DIM + 1) * (size_t)(npart + 1));
    t->order = malloc(sizeof(int) * (size_t)(2 * npart + 1));
    t->work = calloc((size_t)t->nwork, sizeof(struct ngb_work));
    t->parts = calloc((size_t)t->nwork, sizeof(struct node_buffer));
    t->density = malloc(PACKED_SIZE * (size_t)(npart + 1));
    t->hydro = (struct hydro_input *)t->density;
#ifdef INDIVIDUAL_TIMESTEPS
    t->active = calloc((size_t)npart + 1, 1);
    t->wake_bin = calloc((size_t)npart + 1, sizeof(int));
    t->active_list = malloc(sizeof(int) * ((size_t)npart + 1));
    t->active_rank = malloc(sizeof(int) * ((size_t)npart + 1));
    t->nsleeping = calloc((size_t)npart + 1, sizeof(int));
    t->needed = calloc((size_t)npart + 1, 1);
    t->sleeping_h = malloc(sizeof(double) * ((size_t)npart + 1));
    t->ti_end = malloc(sizeof(long long) * ((size_t)npart + 1));
    t->leaf_stamp = calloc((size_t)t->maxnodes, sizeof(long long));
    t->leaf_busy = calloc((size_t)t->maxnodes, sizeof(int));
    t->motion = malloc(sizeof(struct leaf_motion) * (size_t)t->maxnodes);
    if (!t->active || !t->wake_bin || !t->active_list || !t->active_rank || !t->nsleeping ||
        !t->needed || !t->sleeping_h || !t->ti_end || !t->leaf_stamp || !t->leaf_busy ||
        !t->motion) {
        tree_free(t);
        return -1;
    }
#endif
    if (!t->nodes || !t->groups || !t->xh || !t->order || !t->work || !t->parts ||
        !t->density) {
        tree_free(t);
        return -1;
    }
    return 0;
}

static void ranges_free(struct ngb_ranges *r) { free(r->leaf); }

void tree_free(struct tree *t)
{
    for (int k = 0; t->work && k < t->nwork; k++) {
        ranges_free(&t->work[k].group);
        ranges_free(&t->work[k].single);
        free(t->work[k].list.idx);
        free(t->work[k].list.r2);
    }
    free(t->work);
    for (int k = 0; t->parts && k < t->nwork; k++)
        free(t->parts[k].nodes);
    free(t->parts);
    free(t->top.nodes);
    free(t->jobs);
    free(t->final);
    free(t->gather);
    free(t->gather_start);
    free(t->ngather);
    free(t->scatter_start);
    free(t->scatter_count);
    free(t->scatter);
    free(t->nodes);
    free(t->groups);
    free(t->xh);
    free(t->order);
    free(t->density); /* t->hydro shares it */
#ifdef INDIVIDUAL_TIMESTEPS
    free(t->active);
    free(t->wake_bin);
    free(t->active_list);
    free(t->active_rank);
    free(t->nsleeping);
    free(t->needed);
    free(t->sleeping_h);
    free(t->ti_end);
    free(t->leaf_stamp);
    free(t->leaf_busy);
    free(t->motion);
#endif
    memset(t, 0, sizeof(*t));
}

struct ngb_work *ngb_thread_work(const struct tree *t)
{
#ifdef _OPENMP
    return &t->work[omp_get_thread_num()];
#else
    return &t->work[0];
#endif
}

/* Room for `need` elements of `size` bytes in *p, whose capacity is *cap, growing by
 * doubling (only while a run warms up: steps after the first allocate nothing).
 * Returns 0, or -1 when out of memory, *p then unchanged. */
static int reserve(void **p, int *cap, int need, size_t size)
{
    if (need <= *cap)
        return 0;
    int grown = MAX(need, MAX(2 * *cap, 64));
    void *q = realloc(*p, size * (size_t)grown);
    if (!q)
        return -1;
    *p = q;
    *cap = grown;
    return 0;
}

static int new_node(struct node_buffer *b)
{
    if (reserve((void **)&b->nodes, &b->cap, b->n + 1, sizeof(struct node)))
        return -1;
    return b->n++;
}

/* A node's box from the corners lo, hi: padded by a few ulps of the coordinates so
 * that the box tests below, which round, never cut off a particle inside it. */
static void set_box(struct node *nd, const double lo[DIM], const double hi[DIM])
{
    for (int d = 0; d < DIM; d++) {
        nd->centre[d] = 0.5 * (lo[d] + hi[d]);
        nd->half[d] = 0.5 * (hi[d] - lo[d]) + 8.0 * DBL_EPSILON * MAX(fabs(lo[d]), fabs(hi[d]));
    }
}

/* Bounding box and hmax of a node's particles, their indices through `order`. */
static void node_bounds(struct node *nd, const struct particle *P, const int *order)
{
    double lo[DIM], hi[DIM];
    for (int d = 0; d < DIM; d++) {
        lo[d] = INFINITY;
        hi[d] = -INFINITY;
    }
    nd->hmax = 0.0;
    for (int k = nd->start; k < nd->start + nd->count; k++) {
        const struct particle *p = &P[order[k]];
        for (int d = 0; d < DIM; d++) {
            lo[d] = MIN(lo[d], p->Pos[d]);
            hi[d] = MAX(hi[d], p->Pos[d]);
        }
        nd->hmax = MAX(nd->hmax, p->Hsml);
    }
    set_box(nd, lo, hi);
}

/* Largest h of a leaf's particles, from the arrays in tree order (t->xh), which are
 * a few cache lines per leaf where the particles are many. */
static double leaf_hmax(const struct tree *t, const struct node *leaf)
{
    double hmax = 0.0;
    for (int i = leaf->start; i < leaf->start + leaf->count; i++)
        hmax = MAX(hmax, XH(t, DIM, i));
    return hmax;
}

/* Bounding box and hmax, into *box, of the particles of `nd` that are marked (all of
 * them when marks is NULL), from t->xh: the values node_bounds reads from the
 * particles. */
static void xh_bounds(const struct tree *t, const unsigned char *marks, const struct node *nd,
                      struct node *box)
{
    double lo[DIM], hi[DIM], hmax = 0.0;
    for (int d = 0; d < DIM; d++) {
        lo[d] = INFINITY;
        hi[d] = -INFINITY;
    }
    for (int i = nd->start; i < nd->start + nd->count; i++) {
        if (!is_marked(marks, i))
            continue;
        for (int d = 0; d < DIM; d++) {
            lo[d] = MIN(lo[d], XH(t, d, i));
            hi[d] = MAX(hi[d], XH(t, d, i));
        }
        hmax = MAX(hmax, XH(t, DIM, i));
    }
    box->hmax = hmax;
    set_box(box, lo, hi);
}

static int octant(const double pos[DIM], const double centre[DIM])
{
    int oct = 0;
    for (int d = 0; d < DIM; d++)
        if (pos[d] >= centre[d])
            oct |= 1 << d;
    return oct;
}

/* Leaf particles in ID order: with it the tree order depends on the positions alone,
 * not on the order the particles came in, so a restart sums in the same order. */
static void sort_leaf_by_id(int *idx, int count, const struct particle *P)
{
    for (int a = 1; a < count; a++) {
        int moving = idx[a], b = a;
        for (; b > 0 && P[idx[b - 1]].ID > P[moving].ID; b--)
            idx[b] = idx[b - 1];
        idx[b] = moving;
    }
}

/* Build the subtree of `count` particles order[start...] in the cell of the given
 * centre and half-width into b, in preorder.  A subtree of at most `split` particles
 * (split > 0) is not built but left as a job, with a placeholder node (leaf = -1,
 * skip = the job's number).  Returns 0, or -1 when out of memory. */
static int build_node(struct tree *t, struct node_buffer *b, const struct particle *P,
                      int start, int count, const double centre[DIM], double half,
                      int depth, int split)
{
    int k = new_node(b);
    if (k < 0)
        return -1;
    struct node *nd = &b->nodes[k];
    nd->start = start;
    nd->count = count;
    if (count <= split) {
        if (reserve((void **)&t->jobs, &t->maxjobs, t->njobs + 1, sizeof(*t->jobs)))
            return -1;
        struct subtree_job *job = &t->jobs[t->njobs];
        *job = (struct subtree_job){.start = start, .count = count, .depth = depth, .half = half};
        memcpy(job->centre, centre, sizeof(job->centre));
        nd->leaf = -1;
        nd->skip = t->njobs++;
        return 0;
    }
    node_bounds(nd, P, t->order);
    nd->leaf = count <= LEAF_SIZE || depth >= MAX_DEPTH;
    if (nd->leaf)
        sort_leaf_by_id(t->order + start, count, P);
    else {
        /* counting sort of the range into octants, through the second half of order */
        int *idx = t->order + start, *tmp = t->order + t->npart + start;
        int first[NCHILD + 1] = {0};
        for (int m = 0; m < count; m++)
            first[octant(P[idx[m]].Pos, centre) + 1]++;
        for (int c = 0; c < NCHILD; c++)
            first[c + 1] += first[c];
        int fill[NCHILD];
        memcpy(fill, first, sizeof(fill));
        for (int m = 0; m < count; m++)
            tmp[fill[octant(P[idx[m]].Pos, centre)]++] = idx[m];
        for (int m = 0; m < count; m++)
            idx[m] = tmp[m];

        for (int c = 0; c < NCHILD; c++) {
            int n = first[c + 1] - first[c];
            if (n == 0)
                continue;
            double sub[DIM];
            for (int d = 0; d < DIM; d++)
                sub[d] = centre[d] + ((c >> d) & 1 ? 0.5 : -0.5) * half;
            if (build_node(t, b, P, start + first[c], n, sub, 0.5 * half, depth + 1, split))
                return -1;
        }
    }
    b->nodes[k].skip = b->n; /* nodes may have moved in realloc */
    return 0;
}

/* Build the jobs' subtrees, each thread into its own buffer; returns 0 or -1. */
static int build_subtrees(struct tree *t, const struct particle *P)
{
    int failed = 0;
    for (int w = 0; w < t->nwork; w++)
        t->parts[w].n = 0;
#pragma omp parallel for if (t->njobs > 1) schedule(dynamic, 1) default(none) shared(t, P) \
    reduction(| : failed)
    for (int j = 0; j < t->njobs; j++) {
#ifdef _OPENMP
        int me = omp_get_thread_num();
#else
        int me = 0;
#endif
        struct subtree_job *job = &t->jobs[j];
        struct node_buffer *b = &t->parts[me];
        job->worker = me;
        job->first = b->n;
        failed |= build_node(t, b, P, job->start, job->count, job->centre, job->half,
                             job->depth, 0) != 0;
        job->nnodes = b->n - job->first;
    }
    return failed ? -1 : 0;
}

/* The final tree: the top's nodes in preorder with each placeholder replaced by its
 * subtree, skips moved to the final numbering; then the groups, the first nodes down
 * each path with at most GROUP_SIZE particles (or a leaf).  The result is the tree a
 * serial build makes, however the subtrees were shared out. */
static int assemble_tree(struct tree *t)
{
    const struct node_buffer *top = &t->top;
    if (reserve((void **)&t->final, &t->final_cap, top->n + 1, sizeof(int)))
        return -1;
    int *final = t->final, total = 0;
    for (int k = 0; k < top->n; k++) {
        final[k] = total;
        total += top->nodes[k].leaf < 0 ? t->jobs[top->nodes[k].skip].nnodes : 1;
    }
    final[top->n] = total;
    if (reserve((void **)&t->nodes, &t->maxnodes, total, sizeof(struct node)))
        return -1;
    for (int k = 0; k < top->n; k++) {
        const struct node *nd = &top->nodes[k];
        if (nd->leaf >= 0) {
            t->nodes[final[k]] = *nd;
            t->nodes[final[k]].skip = final[nd->skip];
            continue;
        }
        const struct subtree_job *job = &t->jobs[nd->skip];
        const struct node *part = &t->parts[job->worker].nodes[job->first];
        int shift = final[k] - job->first;
        for (int m = 0; m < job->nnodes; m++) {
            t->nodes[final[k] + m] = part[m];
            t->nodes[final[k] + m].skip += shift;
        }
    }
    t->nnodes = total;
    t->ngroups = 0;
    for (int k = 0; k < total;) {
        const struct node *nd = &t->nodes[k];
        if (nd->count <= GROUP_SIZE || nd->leaf) {
            t->groups[t->ngroups++] = k;
            k = nd->skip;
        } else
            k++;
    }
    return 0;
}

/* The permutation goes through the packed buffer, which holds fewer bytes per particle
 * than a particle: slab by slab, the same bytes of every particle (a third of them in
 * 3-D) gathered into it and copied back, with no second particle array.  Only the
 * particles that change place are copied: from one step to the next most keep theirs
 * (the Sedov blast at 32^3: the reordering then takes 0.6% of the run, against 1.5%
 * for a copy of all particles into a second array and back). */
#define SLAB_WORDS (PACKED_SIZE / sizeof(double))
#define SLABS ((sizeof(struct particle) / sizeof(double) + SLAB_WORDS - 1) / SLAB_WORDS)
#define SLAB_SIZE (sizeof(double) * ((sizeof(struct particle) / sizeof(double) + SLABS - 1) / SLABS))

/* Permute the particles into leaf (Morton) order, P[k] = P[order[k]] as it was, and
 * copy their positions and h into t->xh (as each particle's last slab arrives). */
static void reorder_particles(struct tree *t, struct particle *P, int npart)
{
    char *slab = (char *)t->density;
    const int *order = t->order;
#pragma omp parallel if (npart > PARALLEL_MIN) default(none) shared(t, P, npart, slab, order)
    {
        for (size_t first = 0; first < sizeof(struct particle); first += SLAB_SIZE) {
            size_t len = MIN(SLAB_SIZE, sizeof(struct particle) - first);
            int last = first + len == sizeof(struct particle);
#pragma omp for schedule(static)
            for (int k = 0; k < npart; k++)
                if (order[k] != k)
                    memcpy(slab + (size_t)k * SLAB_SIZE, (const char *)&P[order[k]] + first, len);
#pragma omp for schedule(static)
            for (int i = 0; i < npart; i++) {
                if (order[i] != i)
                    memcpy((char *)&P[i] + first, slab + (size_t)i * SLAB_SIZE, len);
                if (last)
                    store_xh(t, i, &P[i]);
            }
        }
    }
}

int tree_build(struct tree *t, struct particle *P, int npart)
{
    double lo[DIM], hi[DIM], centre[DIM], half = 0.0;
    for (int d = 0; d < DIM; d++) {
        lo[d] = INFINITY;
        hi[d] = -INFINITY;
    }
    int *order = t->order;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(P, npart, order) \
    reduction(min : lo[:DIM]) reduction(max : hi[:DIM]) schedule(static)
    for (int i = 0; i < npart; i++) {
        order[i] = i;
        for (int d = 0; d < DIM; d++) {
            lo[d] = MIN(lo[d], P[i].Pos[d]);
            hi[d] = MAX(hi[d], P[i].Pos[d]);
        }
    }
    for (int d = 0; d < DIM; d++) {
        centre[d] = 0.5 * (lo[d] + hi[d]);
        half = MAX(half, 0.5 * (hi[d] - lo[d]));
    }
    /* the top serially; below it, subtrees of at most `split` particles in parallel */
    int split = t->nwork > 1 && npart > PARALLEL_MIN ? MAX(GROUP_SIZE, npart / (8 * t->nwork)) : 0;
    t->top.n = t->njobs = 0;
    if (build_node(t, &t->top, P, 0, npart, centre, half * (1.0 + 1e-12) + 1e-300, 0, split) ||
        build_subtrees(t, P) || assemble_tree(t))
        return -1;

    reorder_particles(t, P, npart);
    t->density_packed = 0; /* the reordering used that buffer */
    return 0;
}

/* The largest over inner node k's children of one of their h fields (hmax, hsleep),
 * given by its offset in struct node. */
static double children_max(const struct node *nodes, int k, size_t field)
{
    double m = 0.0;
    for (int c = k + 1; c < nodes[k].skip; c = nodes[c].skip)
        m = MAX(m, *(const double *)((const char *)&nodes[c] + field));
    return m;
}

/* Box and hmax of an inner node from its children's. */
static void children_bounds(struct node *nodes, int k)
{
    double lo[DIM], hi[DIM];
    for (int d = 0; d < DIM; d++) {
        lo[d] = INFINITY;
        hi[d] = -INFINITY;
    }
    for (int c = k + 1; c < nodes[k].skip; c = nodes[c].skip)
        for (int d = 0; d < DIM; d++) {
            lo[d] = MIN(lo[d], nodes[c].centre[d] - nodes[c].half[d]);
            hi[d] = MAX(hi[d], nodes[c].centre[d] + nodes[c].half[d]);
        }
    set_box(&nodes[k], lo, hi);
    nodes[k].hmax = children_max(nodes, k, offsetof(struct node, hmax));
}

/* The box and largest h of a group's marked particles (sph.h: active_marks), around
 * which the loops collect their neighbours' leaves: with individual steps a group often
 * has a few active particles only, whose neighbours lie in a smaller box than the
 * group's; with the global step (no marks), the group's own box and hmax. */
void marked_bounds(const struct tree *t, const unsigned char *marks, const struct node *group,
                   double centre[DIM], double half[DIM], double *hmax)
{
    struct node box = *group;
    if (marks)
        xh_bounds(t, marks, group, &box);
    for (int d = 0; d < DIM; d++) {
        centre[d] = box.centre[d];
        half[d] = box.half[d];
    }
    *hmax = box.hmax;
}

/* The converged h of the particles whose density was computed (sph.h: is_current)
 * into t->xh, for the transpose; and when the force pass walks the tree (`walk`: a
 * list overflowed), each node's hmax from them, the leaves in parallel, then the
 * other nodes from their children, children before parents (backwards in preorder).
 * Nothing else reads hmax before the next build or refit. */
void tree_update_h(struct tree *t, const struct particle *P, int walk)
{
    struct node *nodes = t->nodes;
    int npart = t->npart, nnodes = t->nnodes;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(t, P, npart) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        if (is_current(t, i))
            XH(t, DIM, i) = P[i].Hsml;
    if (!walk)
        return;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(t, nodes, nnodes) \
    schedule(static)
    for (int k = 0; k < nnodes; k++)
        if (nodes[k].leaf && leaf_current(t, k)) /* a stale leaf's is a bound (tree_refit) */
            nodes[k].hmax = leaf_hmax(t, &nodes[k]);
    for (int k = nnodes - 1; k >= 0; k--)
        if (!nodes[k].leaf)
            nodes[k].hmax = children_max(nodes, k, offsetof(struct node, hmax));
}

/* Squared distance between a node's box and the box of the given centre and half
 * widths (minimum image).  The gap is cut at 0 without a branch: one that gcc makes
 * of MAX(0, gap) took 27% of the mispredicted branches of the Sedov blast with
 * individual steps (cachegrind, 24^3). */
static inline double box_distance2(const struct node *nd, const double centre[DIM],
                                   const double half[DIM])
{
    double d2 = 0.0;
    for (int d = 0; d < DIM; d++) {
        double gap = fabs(nearest_image(centre[d] - nd->centre[d])) - (nd->half[d] + half[d]);
        gap = positive_part(gap);
        d2 += gap * gap;
    }
    return d2;
}

static int ranges_append(struct ngb_ranges *r, const struct node *nodes, int leaf)
{
    if (reserve((void **)&r->leaf, &r->cap, r->n + 1, sizeof(int)))
        return -1;
    r->leaf[r->n++] = leaf;
    r->particles += nodes[leaf].count;
    return 0;
}

/* How far from a node's box a search around a point finds neighbours in it: its
 * radius, or further where the node's particles reach further (enum reach, sph.h). */
static inline double node_reach(const struct node *nd, double radius, enum reach reach)
{
#ifdef INDIVIDUAL_TIMESTEPS
    if (reach == REACH_SLEEPING)
        return MAX(radius, nd->hsleep);
#endif
    return reach == REACH_SCATTER ? MAX(radius, nd->hmax) : radius;
}

/* The leaves that may hold a neighbour (enum reach) of any point in the given box.
 * Returns 0, or -1 when out of memory. */
int ngb_collect(const struct tree *t, const double centre[DIM], const double half[DIM],
                double radius, enum reach reach, struct ngb_ranges *ranges)
{
    ranges->n = ranges->particles = 0;
    int k = 0;
    while (k < t->nnodes) {
        const struct node *nd = &t->nodes[k];
        double r = node_reach(nd, radius, reach);
        if (box_distance2(nd, centre, half) >= r * r) {
            k = nd->skip;
            continue;
        }
        if (nd->leaf && ranges_append(ranges, t->nodes, k))
            return -1;
#ifdef INDIVIDUAL_TIMESTEPS
        if (nd->leaf && !leaf_current(t, k))
            drift_leaf_on_demand(t, k); /* before anyone reads its particles */
#endif
        k = nd->leaf ? nd->skip : k + 1;
    }
    return 0;
}

static int list_reserve(struct ngb_list *list, int n)
{
    int cap = list->cap; /* the two arrays share it */
    return reserve((void **)&list->idx, &cap, n, sizeof(int)) ||
           reserve((void **)&list->r2, &list->cap, n, sizeof(double));
}

/* Squared distance from pos to particle j (minimum image).  Every neighbour test
 * computes it here, so that the transpose below decides "is i in j's list" exactly
 * as j's own search did. */
static inline double distance2_to(const struct tree *t, const double pos[DIM], int j)
{
    double r2 = 0.0;
    for (int d = 0; d < DIM; d++) {
        double dx = nearest_image(pos[d] - XH(t, d, j));
        r2 += dx * dx;
    }
    return r2;
}

/* The h by which each particle reaches out (enum reach), in tree order: every
 * particle's, the sleeping ones' (0 for the active ones), or none. */
static inline const double *reach_lengths(const struct tree *t, enum reach reach)
{
#ifdef INDIVIDUAL_TIMESTEPS
    if (reach == REACH_SLEEPING)
        return t->sleeping_h;
#endif
    return reach == REACH_SCATTER ? &XH(t, DIM, 0) : NULL;
}

/* From the collected leaves, the particles j with |x - x_j| < radius or (enum reach)
 * |x - x_j| < h_j, with their squared distances, in tree order.  Leaves out of this
 * particle's reach are skipped by their box. */
int ngb_select(const struct tree *t, const struct ngb_ranges *ranges, const double pos[DIM],
               double radius, enum reach reach, struct ngb_list *list)
{
    /* one spare slot: the loop below writes before it decides */
    if (list_reserve(list, ranges->particles + 1))
        return -1;
    double r2max = radius * radius, point[DIM] = {0.0};
    const double *hreach = reach_lengths(t, reach);
    int n = 0;
    for (int k = 0; k < ranges->n; k++) {
        const struct node *leaf = &t->nodes[ranges->leaf[k]];
        double r = node_reach(leaf, radius, reach);
        if (box_distance2(leaf, pos, point) >= r * r)
            continue;
        int end = leaf->start + leaf->count;
        for (int j = leaf->start; j < end; j++) {
            /* branch-free: always write slot n, keep it only if j is a neighbour */
            double r2 = distance2_to(t, pos, j), hj = hreach ? hreach[j] : 0.0;
            list->idx[n] = j;
            list->r2[n] = r2;
            n += (r2 < r2max) | (r2 < hj * hj);
        }
    }
    list->n = n;
    return 0;
}

/* The neighbours of one point: collect around it, then select. */
int ngb_gather(const struct tree *t, const double pos[DIM], double radius, enum reach reach,
               struct ngb_ranges *ranges, struct ngb_list *list)
{
    double point[DIM] = {0.0};
    if (ngb_collect(t, pos, point, radius, reach, ranges))
        return -1;
    return ngb_select(t, ranges, pos, radius, reach, list);
}

/* Room for gather lists of `cap` neighbours per particle; allocates only when the
 * capacity grows (the first step, or after a list overflowed).  Called before each
 * density pass, in which the threads pack their lists afresh.  The room is address
 * space: malloc leaves its pages untouched, and the lists touch only what they fill. */
int ngb_reserve_gather(struct tree *t, int cap)
{
    for (int w = 0; w < t->nwork; w++)
        t->work[w].gather_last = -2; /* nobody's predecessor */
    if (cap <= t->gather_cap && t->gather)
        return 0;
    free(t->gather);
    t->gather = malloc(sizeof(int) * (size_t)cap * (size_t)t->npart);
    if (!t->ngather)
        t->ngather = malloc(sizeof(int) * (size_t)t->npart);
    if (!t->gather_start)
        t->gather_start = malloc(sizeof(size_t) * (size_t)t->npart);
    if (!t->scatter_start)
        t->scatter_start = malloc(sizeof(int) * (size_t)(t->npart + 1));
    if (!t->scatter_count)
        t->scatter_count = malloc(sizeof(int) * (size_t)t->nwork * (size_t)t->npart);
    if (!t->gather || !t->ngather || !t->gather_start || !t->scatter_start || !t->scatter_count)
        return -1;
    t->gather_cap = cap;
    return 0;
}

/* Where particle i's gather list goes, for the thread that stores it (at most
 * gather_cap entries, and then ngather[i]): right after the list this thread stored
 * last if that was i - 1's, else at i's own slot i * gather_cap.  A thread so packs
 * the lists of each run of consecutive particles from the run's first slot on, and
 * as no list is longer than gather_cap, never reaches the slot of the next run. */
int *ngb_gather_slot(struct tree *t, int i)
{
    struct ngb_work *w = ngb_thread_work(t);
    size_t at = (size_t)i * (size_t)t->gather_cap;
    if (w->gather_last == i - 1)
        at = t->gather_start[i - 1] + (size_t)MIN(stored_neighbours(t, i - 1), t->gather_cap);
    w->gather_last = i;
    t->gather_start[i] = at;
    return t->gather + at;
}

/* Whether j's gather list holds i: r_ij < h_j, decided as density.c decided it (the
 * distance from j's position, its square root, against j's converged h). */
static inline int in_gather_list_of(const struct tree *t, int j, int i)
{
    double pos[DIM];
    for (int d = 0; d < DIM; d++)
        pos[d] = XH(t, d, j);
    double r2 = distance2_to(t, pos, i), h = XH(t, DIM, j), h2 = h * h;
    /* the root decides only within rounding of h^2 (the margins are 50 times the
     * relative error of h^2 and of the root); elsewhere r2 against h^2 gives the same
     * answer without the root's latency */
    if (r2 < h2 * (1.0 - 1e-14))
        return 1;
    if (r2 > h2 * (1.0 + 1e-14))
        return 0;
    return sqrt(r2) < h;
}

#ifdef INDIVIDUAL_TIMESTEPS
/* The h of a leaf's sleeping particles, 0 for the active ones (sleeping_h), and
 * their largest, the leaf's hsleep. */
static void leaf_sleepers(struct tree *t, struct node *leaf)
{
    double hmax = 0.0;
    for (int i = leaf->start; i < leaf->start + leaf->count; i++) {
        t->sleeping_h[i] = t->active[i] ? 0.0 : XH(t, DIM, i);
        hmax = MAX(hmax, t->sleeping_h[i]);
    }
    leaf->hsleep = hmax;
}

/* A stale leaf's box and h at `time`: those of its last drift, widened by how far its
 * particles can have moved since, |dx_d| <= vmax dt (their velocity holds from their
 * last kick, which came with a drift), and h grown by at most exp(divmax dt / D) (the
 * drift's prediction), with a margin for the rounding of the drift's own arithmetic.
 * The box tests only skip what cannot be a neighbour, so a wider box finds the same
 * neighbours.  All its particles sleep (a leaf with an active one is drifted at the
 * tick), so its sleepers' reach is its hmax. */
static void widen_leaf(struct node *leaf, const struct leaf_motion *m, double time)
{
    double dt = time - m->time;
    for (int d = 0; d < DIM; d++) {
        leaf->centre[d] = m->centre[d];
        leaf->half[d] = m->half[d] + m->vmax * dt * (1.0 + 1e-12);
    }
    leaf->hmax = m->hmax * exp(MAX(0.0, m->divmax) * dt / DIM) * (1.0 + 1e-12);
    leaf->hsleep = leaf->hmax;
}

/* The tree brought to a tick of the individual steps, its structure and the
 * particles' order kept: each current leaf's box and hmax (unless `boxes` is 0: the
 * tree was just built, and every leaf is current) from the present positions and h,
 * which its drift stored in t->xh (store_xh), and its sleeping particles' reach for
 * the active ones' density pass (REACH_SLEEPING: sleeping_h, and each node's hsleep)
 * from the marks of the tick; each stale leaf's widened from its last drift
 * (widen_leaf).  Refitting instead of rebuilding between rebuilds: a rebuild at every
 * tick would cost more than the few active particles' density and force.  Leaves in
 * parallel, then the other nodes from their children, children before parents
 * (backwards in preorder). */
void tree_refit(struct tree *t, int boxes, double time)
{
    struct node *nodes = t->nodes;
    int nnodes = t->nnodes;
#pragma omp parallel for if (t->npart > PARALLEL_MIN) default(none) \
    shared(t, nodes, nnodes, boxes, time) schedule(static)
    for (int k = 0; k < nnodes; k++) {
        if (!nodes[k].leaf)
            continue;
        if (!leaf_current(t, k)) {
            widen_leaf(&nodes[k], &t->motion[k], time);
            continue;
        }
        if (boxes)
            xh_bounds(t, NULL, &nodes[k], &nodes[k]);
        leaf_sleepers(t, &nodes[k]);
    }
    for (int k = nnodes - 1; k >= 0; k--) {
        if (nodes[k].leaf)
            continue;
        if (boxes)
            children_bounds(nodes, k);
        nodes[k].hsleep = children_max(nodes, k, offsetof(struct node, hsleep));
    }
}

/* After the step's close, the motion of each leaf drifted at this tick (struct
 * leaf_motion): its box and h now (the converged h of its active particles), and the
 * velocities of its particles' new steps, which hold until they are next drifted. */
void tree_note_motion(struct tree *t, const struct particle *P, double time)
{
    struct node *nodes = t->nodes;
    int nnodes = t->nnodes;
#pragma omp parallel for if (t->npart > PARALLEL_MIN) default(none) \
    shared(t, P, nodes, nnodes, time) schedule(static)
    for (int k = 0; k < nnodes; k++) {
        if (!nodes[k].leaf || !leaf_current(t, k))
            continue;
        struct node box;
        struct leaf_motion *m = &t->motion[k];
        xh_bounds(t, NULL, &nodes[k], &box);
        m->vmax = 0.0;
        m->divmax = -INFINITY;
        for (int i = nodes[k].start; i < nodes[k].start + nodes[k].count; i++) {
            for (int d = 0; d < DIM; d++)
                m->vmax = MAX(m->vmax, fabs(P[i].Vel[d]));
            m->divmax = MAX(m->divmax, P[i].DivVel);
        }
        for (int d = 0; d < DIM; d++) {
            m->centre[d] = box.centre[d];
            m->half[d] = box.half[d];
        }
        m->hmax = box.hmax;
        m->time = time;
    }
}

/* The active particles, ascending, and the row of each (sph.h: force_rows). */
void tree_list_active(struct tree *t)
{
    int n = 0;
    for (int i = 0; i < t->npart; i++) {
        t->active_rank[i] = t->active[i] ? n : -1;
        if (t->active[i])
            t->active_list[n++] = i;
    }
    t->nactive = n;
}
#endif

/* The force pass's scatter neighbours that are not gather neighbours: for each row j
 * (sph.h: force_rows), the rows i (ascending) with h_j <= r_ij < h_i, which have j in
 * their gather list while j does not have them in its own.  With j's gather list
 * these are all of j's force neighbours among the rows (r < max(h_i, h_j)), each
 * once.  Compressed rows, indexed by row; each thread counts and then fills for its
 * own block of rows, blocks in order, so every row comes out sorted whatever the
 * thread count.  Needs the converged h in t->xh (tree_update_h). */
int ngb_transpose(struct tree *t)
{
    int n = force_rows(t), *start = t->scatter_start;
    int total = 0;
    for (int k = 0; k < n; k++)
        total += t->ngather[row_particle(t, k)];
    /* room for the worst case, every entry one-sided */
    if (reserve((void **)&t->scatter, &t->scatter_cap, total, sizeof(int)))
        return -1;
    /* locals, so that the stores below cannot alias them and force reloads */
    int *gather = t->gather, *scatter = t->scatter, *counts = t->scatter_count;
    const int *ngather = t->ngather;
    const size_t *gather_start = t->gather_start;
#pragma omp parallel if (n > PARALLEL_MIN) default(none) \
    shared(t, n, start, gather, gather_start, ngather, scatter, counts)
    {
#ifdef _OPENMP
        int me = omp_get_thread_num(), nthreads = omp_get_num_threads();
#else
        int me = 0, nthreads = 1;
#endif
        int lo = (int)((long long)n * me / nthreads), hi = (int)((long long)n * (me + 1) / nthreads);
        int *count = counts + (size_t)me * (size_t)n;
        memset(count, 0, sizeof(int) * (size_t)n);
        /* count; a one-sided entry j is noted for the fill as ~j (negative), which the
         * fill turns back: only this thread reads the lists of its block meanwhile */
        for (int k = lo; k < hi; k++) {
            int i = row_particle(t, k), *g = gather + gather_start[i];
            for (int q = 0, m = ngather[i]; q < m; q++) {
                int j = g[q], row = row_of(t, j), one = row >= 0 && !in_gather_list_of(t, j, i);
                if (one) {
                    count[row]++;
                    g[q] = ~j;
                }
            }
        }
#pragma omp barrier
#pragma omp single
        {
            /* row starts, and each block's first slot in each row */
            int next = 0;
            for (int j = 0; j < n; j++) {
                start[j] = next;
                for (int b = 0; b < nthreads; b++) {
                    int *c = &counts[(size_t)b * (size_t)n + j], m = *c;
                    *c = next;
                    next += m;
                }
            }
            start[n] = next;
        }
        for (int k = lo; k < hi; k++) {
            int i = row_particle(t, k), *g = gather + gather_start[i];
            for (int q = 0, m = ngather[i]; q < m; q++)
                if (g[q] < 0) {
                    g[q] = ~g[q];
                    scatter[count[row_of(t, g[q])]++] = i;
                }
        }
    }
    return 0;
}
