/* density.c -- smoothing lengths, densities, the grad-h factor, velocity divergence
 * and curl (Springel & Hernquist 2002, section 2).
 *
 * h_i solves the constraint  alpha_D h_i^D rho_i(h_i) = m_i Nngb.  With
 * W = sigma/h^D w(r/h) this reads  g(h) = sum_j m_j w(r_ij/h) - m_i Nngb/(alpha_D sigma)
 * = 0, and g grows monotonically with h, so a Newton iteration kept inside a
 * bisection bracket always converges.  The neighbours are gathered once within a
 * margin around the current h and reused for every iteration that stays inside it;
 * with the global step each iteration takes all the density's sums, so the one that
 * converges has given rho, the grad-h factor, div v and curl v as well (newton_sums).
 * With individual steps the pass also keeps the active particles' neighbour lists
 * for the force pass and marks their sleeping neighbours (keep_neighbours), and with
 * REFRESH_SLEEPERS a second pass gives those their density too (refresh_halo).
 * With LINEAR_GRADIENTS one more loop over the neighbours at the solved h gives the
 * inverse moment matrix and the linear-exact velocity gradient, from which div v and
 * curl v are then taken (set_linear_gradients).
 */
#include <float.h>
#include <math.h>
#include <stdio.h>

#include "kernel.h"
#include "sph.h"

/* Gather radius over the current h.  h is predicted in the drift, so the solution
 * rarely leaves it (0.35% of the particles re-gather in the Sedov blast), and every
 * candidate between h and the margin costs a kernel evaluation per Newton step. */
#define SEARCH_MARGIN 1.03
#define H_TOLERANCE 1e-10 /* relative tolerance on the constraint g(h) */
#define H_STEP_DONE 1e-3 /* relative Newton step ending an individual pass's iteration */
#define H_MAX_ITER 200

/* Whether this is the individual steps' density pass, with particles asleep and an
 * active particle's h predicted over its whole step, or the global step's, which a
 * build with individual steps also takes in an output interval of global steps
 * (integrate_individual.c).  The individual steps' candidates include the sleeping j
 * with r_ij < h_j (REACH_SLEEPING, sph.h): force neighbours of i that keep no list of
 * their own (keep_neighbours).  The sums skip those beyond h_i (sum_neighbours). */
static inline int individual_pass(const struct tree *t)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return !t->global_steps;
#else
    (void)t;
    return 0;
#endif
}

/* Sums over a particle's neighbours at a trial h (sum_neighbours). */
struct neighbour_sums {
    double w;    /* sum m_j w(u_ij): g(h) = w - target */
    double dg;   /* dg/dh */
    double dh;   /* sum m_j (D w + u w'), for d rho / dh */
    double div;  /* sum m_j w'/r v_ij . x_ij */
    double curl; /* |sum m_j w'/r x_ij x v_ij| */
};

/* The sums over the gathered neighbours (r[k] their distances) at a trial h, in the
 * dimensionless w(u), w'(u); the factors of h are applied once, in set_density.
 * w = w' = 0 from u = 1 on, so the candidates beyond h would add exact zeros and are
 * skipped (about a tenth of them: the search margin, and with individual steps the
 * sleeping j that reach i): each Newton step's sums are those over the neighbours
 * inside h, and the last step's give the density without a further pass. */
static void sum_neighbours(const struct density_input *in, int i,
                           const struct ngb_list *list, const double *r, double h,
                           struct neighbour_sums *s)
{
    const struct density_input *pi = &in[i];
    double hinv = 1.0 / h, sum_w = 0.0, dg = 0.0, sum_dh = 0.0, div = 0.0;
#if DIM == 2
    double curl = 0.0;
#elif DIM == 3
    double curl[3] = {0.0, 0.0, 0.0};
#endif
    for (int k = 0; k < list->n; k++) {
        double u = r[k] * hinv;
        if (u >= 1.0)
            continue; /* w = w' = 0: it would add exact zeros */
        const struct density_input *pj = &in[list->idx[k]];
        double w = kernel_shape(u), dw = kernel_shape_deriv(u);
        sum_w += pj->Mass * w;
        dg -= pj->Mass * dw * u * hinv;
        sum_dh += pj->Mass * (DIM * w + u * dw);
#ifndef LINEAR_GRADIENTS /* which gives div v and curl v itself (set_linear_gradients) */
        /* w'(0) = 0, so i itself (r = 0) adds nothing; the max only avoids 0/0 */
        double dx[DIM], dv[DIM], fac = pj->Mass * dw / MAX(r[k], DBL_MIN), vdotx = 0.0;
        for (int d = 0; d < DIM; d++) {
            dx[d] = nearest_image(pi->Pos[d] - pj->Pos[d]);
            dv[d] = pi->VelPred[d] - pj->VelPred[d];
            vdotx += dv[d] * dx[d];
        }
        div -= fac * vdotx;
#if DIM == 2
        curl += fac * (dx[0] * dv[1] - dx[1] * dv[0]);
#elif DIM == 3
        curl[0] += fac * (dx[1] * dv[2] - dx[2] * dv[1]);
        curl[1] += fac * (dx[2] * dv[0] - dx[0] * dv[2]);
        curl[2] += fac * (dx[0] * dv[1] - dx[1] * dv[0]);
#endif
#endif /* LINEAR_GRADIENTS */
    }
    s->w = sum_w;
    s->dg = dg;
    s->dh = sum_dh;
    s->div = div;
#if DIM == 2
    s->curl = fabs(curl);
#elif DIM == 3
    s->curl = sqrt(curl[0] * curl[0] + curl[1] * curl[1] + curl[2] * curl[2]);
#else
    s->curl = 0.0;
#endif
}

/* The Newton steps' sums alone, g(h) + target and dg/dh, in the order and with the
 * arithmetic of sum_neighbours, so that the iteration and the h it converges to are
 * the same bits. */
static void sum_constraint(const struct density_input *in, const struct ngb_list *list,
                           const double *r, double h, struct neighbour_sums *s)
{
    double hinv = 1.0 / h, sum_w = 0.0, dg = 0.0;
    for (int k = 0; k < list->n; k++) {
        double u = r[k] * hinv;
        if (u >= 1.0)
            continue; /* as in sum_neighbours */
        const struct density_input *pj = &in[list->idx[k]];
        double w = kernel_shape(u), dw = kernel_shape_deriv(u);
        sum_w += pj->Mass * w;
        dg -= pj->Mass * dw * u * hinv;
    }
    s->w = sum_w;
    s->dg = dg;
}

/* The sums of a Newton step, and those at the h it stops at.  The global step predicts
 * h well (1.6 sums per particle in the Sedov blast at 32^3): each step takes all the
 * sums, and the last one's are the density's.  At the start h is the initial
 * conditions' guess (t->h_guessed): the steps take g and dg/dh alone, and the rest are
 * summed once at the end, a second pass over the candidates; both ways give the same
 * h, bit for bit (sum_constraint).  An active particle's h is predicted over its whole
 * step, off by 1.2e-3 on average in that blast: its first step takes all the sums,
 * which end the iteration for 89% of the particles (step_to_solution), and the later
 * ones g and dg/dh alone. */
static inline int constraint_alone(const struct tree *t, int individual, int iter)
{
    return individual ? iter > 1 : t->h_guessed;
}

static inline void newton_sums(int alone, const struct density_input *in, int i,
                               const struct ngb_list *list, const double *r, double h,
                               struct neighbour_sums *s)
{
    if (alone)
        sum_constraint(in, list, r, h, s);
    else
        sum_neighbours(in, i, list, r, h, s);
}

static inline void final_sums(int alone, const struct density_input *in, int i,
                              const struct ngb_list *list, const double *r, double h,
                              struct neighbour_sums *s)
{
    if (alone)
        sum_neighbours(in, i, list, r, h, s);
}

/* With individual steps a Newton step (not a bisection) below H_STEP_DONE h ends the
 * iteration: g being C^2 in h (the kernels are), the error left after it is of the
 * order of the step's square, 1e-6 of h.  In the Sedov blast at 32^3 the constraint
 * then holds to 2e-7 on average and 1.3e-5 at worst (6e-4 of a neighbour; SWIFT stops
 * at a change of h below 1e-4 of it, GADGET-2 within a neighbour or two), and 88% of
 * the active particles' predicted h are within 1e-3 of the solution.  With the global
 * step, which keeps the lecture's iteration, the sums at the new h are those of the
 * next step: nothing to save. */
static inline int newton_step_converged(int individual, double next, double h)
{
    return individual && fabs(next - h) <= H_STEP_DONE * h;
}

/* The sums at next, where a converged Newton step from h ends.  After steps that took
 * g and dg/dh alone they are summed there.  After the first step, which took all the
 * sums at the predicted h, the density's sum is carried to next to first order,
 * w(next) = w(h) + dg/dh (next - h), with an error of the order of the step's square,
 * that of the constraint itself (2.9e-6 of rho at worst at the outputs of Sedov 24^3);
 * the grad-h, div v and curl v sums stay those at h, an error of the first order in
 * the step, below H_STEP_DONE h.  That saves a pass over the candidates for 89% of
 * the active particles of the Sedov blast at 32^3: over its density passes, the
 * start's included, 1.06 full and 0.24 constraint sums a particle instead of 1.00 and
 * 1.19. */
static void step_to_solution(int alone, const struct density_input *in, int i,
                             const struct ngb_list *list, const double *r, double h,
                             double next, struct neighbour_sums *s)
{
    final_sums(alone, in, i, list, r, next, s);
    if (!alone)
        s->w += s->dg * (next - h);
}

/* Replace the list's squared distances by distances, in place: every use below
 * needs r, and taking the root once saves one per Newton iteration. */
static double *neighbour_distances(struct ngb_list *list)
{
    double *r = list->r2;
    for (int k = 0; k < list->n; k++)
        r[k] = sqrt(r[k]);
    return r;
}

/* Solve the smoothing-length constraint for particle i, starting from the neighbours
 * in w->list (all j within SEARCH_MARGIN h_i), and keep the sums at the solution in
 * *s; returns 0 on convergence, -1 if the iteration did not converge (h and *s then
 * those of the last iterate), -2 when out of memory. */
static int solve_hsml(struct particle *P, int i, const struct params *par,
                      const struct tree *t, enum reach reach, struct ngb_work *w,
                      struct neighbour_sums *s)
{
    double target = P[i].Mass * par->Nngb / (VOLUME_FACTOR * KERNEL_NORM);
    double h = P[i].Hsml, lo = 0.0, hi = INFINITY;
    double radius = SEARCH_MARGIN * h;
    double *r = neighbour_distances(&w->list);
    const struct density_input *in = t->density;
    const int individual = individual_pass(t);
    int iter = 0, alone = 0;
    while (iter < H_MAX_ITER) {
        while (iter++ < H_MAX_ITER) {
            alone = constraint_alone(t, individual, iter);
            newton_sums(alone, in, i, &w->list, r, h, s);
            double g = s->w - target, dg = s->dg;
            P[i].Hsml = h;
            if (fabs(g) <= H_TOLERANCE * target) {
                final_sums(alone, in, i, &w->list, r, h, s);
                return 0;
            }
            if (g < 0.0)
                lo = h;
            else
                hi = h;
            double next = dg > 0.0 ? h - g / dg : 2.0 * h;
            if (!(next > lo && next < hi)) { /* Newton left the bracket: bisect */
                next = isfinite(hi) ? 0.5 * (lo + hi) : 2.0 * h;
            } else if (newton_step_converged(individual, next, h) && next < radius) {
                step_to_solution(alone, in, i, &w->list, r, h, next, s);
                P[i].Hsml = next;
                return 0;
            }
            h = next;
            if (h >= radius)
                break; /* outside the gathered neighbours: gather again */
        }
        radius = SEARCH_MARGIN * h;
        if (ngb_gather(t, P[i].Pos, radius, reach, &w->single, &w->list))
            return -2;
        r = neighbour_distances(&w->list);
    }
    final_sums(alone, in, i, &w->list, r, P[i].Hsml, s);
    return -1;
}

/* Density, grad-h factor and, with `rates`, div v and |curl v| of particle i from the
 * sums at its h (with LINEAR_GRADIENTS div v and curl v come from set_linear_gradients
 * instead): W = sigma h^-D w,  dW/dr = sigma h^-(D+1) w',
 * dW/dh = -sigma h^-(D+1) (D w + u w').  A refreshed sleeper (refresh_halo) keeps its
 * rates; its sums take div v and curl v all the same: a test for `rates` per neighbour
 * in sum_neighbours cost the global step 1.7% of its instructions (Sedov 24^3), and
 * skipping them saves the refresh 3%. */
static void set_density(struct particle *pi, const struct neighbour_sums *s, int rates)
{
    double h = pi->Hsml, norm = KERNEL_NORM / pow_dim(h), dnorm = norm * (1.0 / h);
    double rho = norm * s->w, drho_dh = -dnorm * s->dh;
    pi->Density = rho;
    pi->DhsmlDensityFactor = 1.0 / (1.0 + h * drho_dh / (DIM * rho));
#ifndef LINEAR_GRADIENTS
    if (rates) {
        pi->DivVel = dnorm * s->div / rho;
        pi->CurlVel = dnorm * s->curl / rho;
    }
#else
    (void)rates;
#endif
}

#ifdef LINEAR_GRADIENTS
/* The inverse of a symmetric matrix by its NSHEAR components (sph.h), by cofactors;
 * zero for a singular one (a particle without neighbours around it), so that its
 * gradients are zero rather than NaN. */
static void sym_inverse(const double m[NSHEAR], double inv[NSHEAR])
{
#if DIM == 1
    inv[0] = m[0] != 0.0 ? 1.0 / m[0] : 0.0;
#elif DIM == 2
    double det = m[0] * m[1] - m[2] * m[2];
    if (det == 0.0)
        det = INFINITY;
    inv[0] = m[1] / det;
    inv[1] = m[0] / det;
    inv[2] = -m[2] / det;
#else
    double xx = m[0], yy = m[1], zz = m[2], xy = m[3], xz = m[4], yz = m[5];
    double cxx = yy * zz - yz * yz, cyy = xx * zz - xz * xz, czz = xx * yy - xy * xy;
    double cxy = xz * yz - xy * zz, cxz = xy * yz - xz * yy, cyz = xy * xz - xx * yz;
    double det = xx * cxx + xy * cxy + xz * cxz;
    if (det == 0.0)
        det = INFINITY;
    inv[0] = cxx / det;
    inv[1] = cyy / det;
    inv[2] = czz / det;
    inv[3] = cxy / det;
    inv[4] = cxz / det;
    inv[5] = cyz / det;
#endif
}

/* At particle i's solved h and density: the inverse C_i of the moment matrix
 * tau_i = sum_j (m_j/rho_i)(x_j - x_i)(x_j - x_i)^T W(r_ij, h_i) (Garcia-Senz, Cabezon
 * & Escartin 2012, eq. 6), and the linear-exact velocity gradient (linear_gradient,
 * sph.h), whose trace and antisymmetric part replace the kernel estimates of div v
 * and |curl v| (set_density), exact for a linear velocity field.  The list's r2 holds
 * distances (neighbour_distances); candidates beyond h add zeros. */
static void set_linear_gradients(struct particle *pi, const struct density_input *in,
                                 int i, const struct ngb_list *list, const double *r)
{
    double hinv = 1.0 / pi->Hsml, tau[NSHEAR] = {0.0}, dv_dx[DIM][DIM] = {{0.0}};
    for (int k = 0; k < list->n; k++) {
        const struct density_input *pj = &in[list->idx[k]];
        double mw = pj->Mass * kernel_shape(r[k] * hinv), dx[DIM], dv[DIM];
        for (int d = 0; d < DIM; d++) {
            dx[d] = nearest_image(pj->Pos[d] - in[i].Pos[d]);
            dv[d] = pj->VelPred[d] - in[i].VelPred[d];
        }
        for (int a = 0; a < DIM; a++) {
            for (int b = a; b < DIM; b++)
                tau[sym_index(a, b)] += mw * dx[a] * dx[b];
            for (int b = 0; b < DIM; b++)
                dv_dx[a][b] += mw * dv[a] * dx[b];
        }
    }
    /* W / rho = KERNEL_NORM h^-D w / rho: the same factor on both sums */
    double scale = KERNEL_NORM / (pow_dim(pi->Hsml) * pi->Density);
    for (int c = 0; c < NSHEAR; c++)
        tau[c] *= scale;
    sym_inverse(tau, pi->GradMatrix);
    double div = 0.0;
    for (int a = 0; a < DIM; a++) {
        for (int b = 0; b < DIM; b++)
            dv_dx[a][b] *= scale;
        linear_gradient(pi->GradMatrix, dv_dx[a], &pi->VelGrad[a * DIM]);
        div += pi->VelGrad[a * DIM + a];
    }
    const double *g = pi->VelGrad;
    pi->DivVel = div;
#if DIM == 2
    pi->CurlVel = fabs(g[2] - g[1]); /* dv_y/dx - dv_x/dy */
#elif DIM == 3
    double wx = g[7] - g[5], wy = g[2] - g[6], wz = g[3] - g[1];
    pi->CurlVel = sqrt(wx * wx + wy * wy + wz * wz);
#else
    (void)g;
    pi->CurlVel = 0.0;
#endif
}
#endif

/* Keep particle i's gather list, the j != i with r_ij < h_i, for the force pass, and
 * count its neighbours, i itself included (the list's r2 holds distances r here, see
 * neighbour_distances); with individual steps the sleeping j with h_i <= r_ij < h_j
 * follow it (sph.h, struct tree: the candidates hold them, individual_pass).  Returns
 * 1 if the lists do not fit. */
static int keep_neighbours(struct tree *t, struct particle *P, int i,
                           const struct ngb_list *list)
{
    int n = 0, cap = t->gather_cap, *g = ngb_gather_slot(t, i);
    double h = P[i].Hsml;
    for (int k = 0; k < list->n; k++) {
        int j = list->idx[k];
        if (list->r2[k] < h && j != i) {
            if (n < cap)
                g[n] = j;
            n++;
        }
    }
    t->ngather[i] = n;
    P[i].NumNgb = n + 1; /* i is in its own list: r = 0 */
#ifdef INDIVIDUAL_TIMESTEPS
    int m = n, sleepers = individual_pass(t); /* in a global step none sleeps */
    for (int k = 0; k < list->n && sleepers; k++) {
        /* a sleeping j's h, not written in this pass, as the search read it (0 for an
         * active j): sleeping_h is in tree order and in cache, P[j] is not */
        int j = list->idx[k];
        double r = list->r2[k], hj = t->sleeping_h[j];
        if (hj == 0.0)
            continue;
        int gathered = r < h, reaching = r < hj;
        if (!gathered && reaching) {
            if (m < cap)
                g[m] = j;
            m++;
        }
        /* a sleeping force neighbour (sph.h, struct tree: needed); several threads may
         * mark the same j, with the same value */
        if (gathered || reaching)
            __atomic_store_n(&t->needed[j], 1, __ATOMIC_RELAXED);
    }
    t->nsleeping[i] = m - n;
    n = m;
#endif
    return n > cap;
}

/* Room for the gather lists of the force pass; returns 0, or -1 when out of memory. */
static int reserve_gather_lists(struct tree *t, const struct params *par)
{
#ifdef INDIVIDUAL_TIMESTEPS
    tree_list_active(t);
#endif
    return ngb_reserve_gather(t, t->gather_cap ? t->gather_cap : (int)(2.0 * par->Nngb) + 16);
}

/* After the density pass: the transposed gather lists for the force pass, or, when a
 * list overflowed, room for longer ones next step (the force pass then walks the
 * tree); returns 0, or -1 when out of memory. */
static int prepare_force_lists(struct tree *t, int overflow)
{
    t->gather_ok = !overflow;
    if (!overflow)
        return ngb_transpose(t);
    int most = 0;
    for (int k = 0; k < force_rows(t); k++)
        most = MAX(most, stored_neighbours(t, row_particle(t, k)));
    return ngb_reserve_gather(t, most + most / 4 + 8);
}

/* Count particle i's neighbours inside h, i itself included (the list's r2 holds
 * distances r here, see neighbour_distances), keeping no list. */
static void count_neighbours(struct particle *p, const struct ngb_list *list)
{
    int n = 0;
    for (int k = 0; k < list->n; k++)
        n += list->r2[k] < p->Hsml;
    p->NumNgb = n;
}

/* Density of the marked particles (sph.h: active_marks) of every group, whose
 * candidates are collected once per group; their lists are kept for the force pass
 * (with `overflow`, set when a list does not fit), or, with overflow NULL (the
 * refreshed sleepers, refresh_halo), their neighbours only counted and their velocity
 * gradients left alone.  A worksharing loop of the density's parallel region:
 * *failed, *nomem and *overflow are the thread's. */
static void density_of_marked(struct particle *P, const struct params *par, struct tree *t,
                              const unsigned char *marks, struct ngb_work *w,
                              int *failed, int *nomem, int *overflow)
{
    int keep = overflow != NULL;
    /* static: contiguous groups, mostly the particles this thread packed (hydro.c) */
#pragma omp for schedule(static)
    for (int g = 0; g < t->ngroups; g++) {
        const struct node *group = &t->nodes[t->groups[g]];
        int first = group->start, end = group->start + group->count;
        if (!group_has_marked(marks, group))
            continue;
        double radius = 0.0, centre[DIM], half[DIM], hmax;
        for (int i = first; i < end; i++)
            if (is_marked(marks, i))
                radius = MAX(radius, SEARCH_MARGIN * P[i].Hsml);
        marked_bounds(t, marks, group, centre, half, &hmax);
        /* the halo keeps no lists: gather only */
        enum reach reach = keep && individual_pass(t) ? REACH_SLEEPING : REACH_GATHER;
        if (ngb_collect(t, centre, half, radius, reach, &w->group)) {
            *nomem = 1;
            continue;
        }
        for (int i = first; i < end; i++) {
            if (!is_marked(marks, i))
                continue;
            if (ngb_select(t, &w->group, P[i].Pos, SEARCH_MARGIN * P[i].Hsml, reach,
                           &w->list)) {
                *nomem = 1;
                continue;
            }
            struct neighbour_sums sums = {0};
            int status = solve_hsml(P, i, par, t, reach, w, &sums);
            if (status == -2) {
                *nomem = 1;
                continue;
            }
            if (status == -1 && i < *failed)
                *failed = i;
            set_density(&P[i], &sums, keep);
#ifdef LINEAR_GRADIENTS
            if (keep)
                set_linear_gradients(&P[i], t->density, i, &w->list, w->list.r2);
#endif
            if (keep)
                *overflow |= keep_neighbours(t, P, i, &w->list);
            else
                count_neighbours(&P[i], &w->list);
        }
    }
}

#ifdef REFRESH_SLEEPERS
/* The sleeping force neighbours of the active particles (the halo) get h, density and
 * the grad-h factor at the present positions, as the active ones do: the force on an
 * active particle is then the gradient of the thermal energy at its neighbours'
 * present densities (Springel & Hernquist 2002), not at the drift's prediction of
 * them.  Their rates stay those of their last update: acceleration, entropy rate,
 * time bin, and div v and curl v.  Refreshed, these two would change the Balsara
 * switch of the sleepers' pairs with active neighbours, whose other half, the
 * sleepers' own entropy rate, has the switch of their last update.  Sedov 32^3:
 * energy +5.3e-4 so, +1.01e-3 with div v and curl v refreshed too (+1.02e-3 when the
 * drift still predicts from their first values), +1.34e-3 without the refresh
 * (docs/performance.md).  The halo is what the first pass marked in t->needed
 * (keep_neighbours). */
static void refresh_halo(struct particle *P, const struct params *par, struct tree *t,
                         struct ngb_work *w, int *failed, int *nomem)
{
    density_of_marked(P, par, t, t->needed, w, failed, nomem, NULL);
}

/* After refresh_halo: of the sleeping one-sided neighbours j of each active particle i
 * (sph.h, struct tree), those still reaching it, r_ij < h_j with the refreshed h_j. */
static void prune_sleeping_lists(struct tree *t, const struct particle *P)
{
#pragma omp for schedule(static)
    for (int k = 0; k < t->nactive; k++) {
        int i = t->active_list[k], *g = t->gather + t->gather_start[i] + t->ngather[i];
        if (t->ngather[i] + t->nsleeping[i] > t->gather_cap)
            continue; /* overflowed: the force pass walks the tree */
        int n = 0;
        for (int q = 0; q < t->nsleeping[i]; q++) {
            int j = g[q];
            double r2 = 0.0;
            for (int d = 0; d < DIM; d++) {
                double dx = nearest_image(P[i].Pos[d] - P[j].Pos[d]);
                r2 += dx * dx;
            }
            if (sqrt(r2) < P[j].Hsml)
                g[n++] = j;
        }
        t->nsleeping[i] = n;
    }
}
#endif

int compute_density(struct particle *P, int npart, const struct params *par,
                    struct tree *t, struct run_error *err)
{
    int failed = npart; /* lowest index of a particle whose h did not converge */
    int nomem = 0, overflow = 0;
    if (reserve_gather_lists(t, par)) {
        err->code = RUN_NO_MEMORY;
        snprintf(err->msg, ERRMSG_LEN, "out of memory for the neighbour lists");
        return -1;
    }
#pragma omp parallel if (npart > PARALLEL_MIN) default(none) shared(P, npart, par, t) \
    reduction(min : failed) reduction(| : nomem, overflow)
    {
        struct ngb_work *w = ngb_thread_work(t);
        if (!t->density_packed) {
#pragma omp for schedule(static)
            for (int i = 0; i < npart; i++)
                pack_density_input(&t->density[i], &P[i]);
        }
        density_of_marked(P, par, t, active_marks(t), w, &failed, &nomem, &overflow);
#ifdef REFRESH_SLEEPERS
        refresh_halo(P, par, t, w, &failed, &nomem);
        prune_sleeping_lists(t, P);
#endif
    }
    t->density_packed = 0; /* the force pass packs its own input there */
    tree_update_h(t, P, overflow); /* the converged h, for the transpose (and the walk) */
    if (nomem || prepare_force_lists(t, overflow)) {
        err->code = RUN_NO_MEMORY;
        snprintf(err->msg, ERRMSG_LEN, "out of memory in the neighbour search");
        return -1;
    }
    if (failed < npart) {
        const struct particle *p = &P[failed];
        err->code = RUN_H_NOT_CONVERGED;
        err->particle = failed;
        snprintf(err->msg, ERRMSG_LEN,
                 "smoothing length iteration did not converge for particle ID %lld "
                 "(h = %g, rho = %g, neighbours %g) after %d iterations; check Nngb "
                 "and the initial conditions",
                 p->ID, p->Hsml, p->Density, p->NumNgb, H_MAX_ITER);
        return -1;
    }
    return 0;
}

/* Pressure, sound speed and Balsara switch from the predicted entropy:
 * P = A rho^gamma, c = sqrt(gamma P / rho), F = |div v|/(|div v| + |curl v| + 1e-4 c/h). */
void eos_particle(struct particle *p, double gamma)
{
    p->Pressure = p->EntropyPred * pow(p->Density, gamma);
    p->SoundSpeed = sqrt(gamma * p->Pressure / p->Density);
    double adiv = fabs(p->DivVel);
    p->Balsara = adiv / (adiv + p->CurlVel + 1e-4 * p->SoundSpeed / p->Hsml);
}

/* The equation of state of the particles whose density was just computed, and of the
 * sleeping ones they read. */
void compute_eos(struct particle *P, int npart, const struct params *par,
                 const struct tree *t)
{
    double gamma = par->Gamma;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(P, npart, gamma, t) \
    schedule(static)
    for (int i = 0; i < npart; i++)
        if (is_current(t, i))
            eos_particle(&P[i], gamma);
}
