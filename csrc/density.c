/* density.c -- smoothing lengths, densities, the grad-h factor, velocity divergence
 * and curl (Springel & Hernquist 2002, section 2).
 *
 * h_i solves the constraint  alpha_D h_i^D rho_i(h_i) = m_i Nngb.  With
 * W = sigma/h^D w(r/h) this reads  g(h) = sum_j m_j w(r_ij/h) - m_i Nngb/(alpha_D sigma)
 * = 0, and g grows monotonically with h, so a Newton iteration kept inside a
 * bisection bracket always converges.  The neighbours are gathered once within a
 * margin around the current h and reused for every iteration that stays inside it.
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
#define H_MAX_ITER 200

/* g(h) and dg/dh over the gathered neighbours (r[k] their distances). */
static void constraint(const struct density_input *in, const struct ngb_list *list,
                       const double *r, double h, double target, double *g, double *dg)
{
    double sum = 0.0, dsum = 0.0, hinv = 1.0 / h;
    for (int k = 0; k < list->n; k++) { /* w(u) = 0 from u = 1 on: no branch needed */
        double m = in[list->idx[k]].Mass, u = r[k] * hinv;
        sum += m * kernel_shape(u);
        dsum -= m * kernel_shape_deriv(u) * u * hinv;
    }
    *g = sum - target;
    *dg = dsum;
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
 * in w->list (all j within SEARCH_MARGIN h_i); returns 0 on convergence, -1 if the
 * iteration did not converge, -2 when out of memory. */
static int solve_hsml(struct particle *P, int i, const struct params *par,
                      const struct tree *t, struct ngb_work *w)
{
    double target = P[i].Mass * par->Nngb / (VOLUME_FACTOR * KERNEL_NORM);
    double h = P[i].Hsml, lo = 0.0, hi = INFINITY;
    double radius = SEARCH_MARGIN * h;
    double *r = neighbour_distances(&w->list);
    int iter = 0;
    while (iter < H_MAX_ITER) {
        while (iter++ < H_MAX_ITER) {
            double g, dg;
            constraint(t->density, &w->list, r, h, target, &g, &dg);
            if (fabs(g) <= H_TOLERANCE * target) {
                P[i].Hsml = h;
                return 0;
            }
            if (g < 0.0)
                lo = h;
            else
                hi = h;
            double next = dg > 0.0 ? h - g / dg : 2.0 * h;
            if (!(next > lo && next < hi)) /* Newton left the bracket: bisect */
                next = isfinite(hi) ? 0.5 * (lo + hi) : 2.0 * h;
            h = next;
            if (h >= radius)
                break; /* outside the gathered neighbours: gather again */
        }
        radius = SEARCH_MARGIN * h;
        if (ngb_gather(t, P[i].Pos, radius, 0, &w->single, &w->list))
            return -2;
        r = neighbour_distances(&w->list);
    }
    P[i].Hsml = h;
    return -1;
}

/* Keep, in place, the neighbours inside the converged h (i itself included); the
 * list's r2 holds distances r here (see neighbour_distances). */
static void keep_inside(struct ngb_list *list, double h)
{
    int n = 0;
    for (int k = 0; k < list->n; k++) { /* branch-free, as in ngb_select */
        list->idx[n] = list->idx[k];
        list->r2[n] = list->r2[k];
        n += list->r2[k] < h;
    }
    list->n = n;
}

/* Density, grad-h factor, div v and |curl v| of particle i from the neighbours inside
 * its converged h.  The sums run over the dimensionless w(u), w'(u); the factors of
 * h are applied once at the end:  W = sigma h^-D w,  dW/dr = sigma h^-(D+1) w',
 * dW/dh = -sigma h^-(D+1) (D w + u w'). */
static void density_sums(struct particle *pi, const struct density_input *in,
                         const struct ngb_list *list)
{
    double h = pi->Hsml, hinv = 1.0 / h;
    double sum_w = 0.0, sum_dh = 0.0, div = 0.0;
#if DIM == 2
    double curl = 0.0;
#elif DIM == 3
    double curl[3] = {0.0, 0.0, 0.0};
#endif
    for (int k = 0; k < list->n; k++) {
        double r = list->r2[k]; /* holds the distance after solve_hsml */
        const struct density_input *pj = &in[list->idx[k]];
        double u = r * hinv, w = kernel_shape(u), dw = kernel_shape_deriv(u);
        sum_w += pj->Mass * w;
        sum_dh += pj->Mass * (DIM * w + u * dw);
        /* w'(0) = 0, so i itself (r = 0) adds nothing; the max only avoids 0/0 */
        double dx[DIM], dv[DIM], fac = pj->Mass * dw / MAX(r, DBL_MIN), vdotx = 0.0;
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
    }
    double norm = KERNEL_NORM / pow_dim(h), dnorm = norm * hinv;
    double rho = norm * sum_w, drho_dh = -dnorm * sum_dh;
    pi->Density = rho;
    pi->DhsmlDensityFactor = 1.0 / (1.0 + h * drho_dh / (DIM * rho));
    pi->DivVel = dnorm * div / rho;
#if DIM == 1
    pi->CurlVel = 0.0;
#elif DIM == 2
    pi->CurlVel = dnorm * fabs(curl) / rho;
#else
    pi->CurlVel = dnorm * sqrt(curl[0] * curl[0] + curl[1] * curl[1] + curl[2] * curl[2]) / rho;
#endif
    pi->NumNgb = list->n;
}

/* Keep particle i's gather list (j != i with r_ij < h_i, all of the list but i) for
 * the force pass; returns 1 if it does not fit. */
static int store_gather_list(struct tree *t, int i, const struct ngb_list *list)
{
    int n = 0, cap = t->gather_cap, *g = &t->gather[(size_t)i * cap];
    for (int k = 0; k < list->n; k++) {
        int j = list->idx[k];
        if (j != i) {
            if (n < cap)
                g[n] = j;
            n++;
        }
    }
    t->ngather[i] = n;
    return n > cap;
}

static void pack_density_input(struct density_input *in, const struct particle *p)
{
    for (int d = 0; d < DIM; d++) {
        in->Pos[d] = p->Pos[d];
        in->VelPred[d] = p->VelPred[d];
    }
    in->Mass = p->Mass;
}

int compute_density(struct particle *P, int npart, const struct params *par,
                    struct tree *t, struct run_error *err)
{
    int failed = npart; /* lowest index of a particle whose h did not converge */
    int nomem = 0, overflow = 0;
    if (ngb_reserve_gather(t, t->gather_cap ? t->gather_cap : (int)(2.0 * par->Nngb) + 16)) {
        err->code = RUN_NO_MEMORY;
        snprintf(err->msg, ERRMSG_LEN, "out of memory for the neighbour lists");
        return -1;
    }
#pragma omp parallel if (npart > PARALLEL_MIN) default(none) shared(P, npart, par, t) \
    reduction(min : failed) reduction(| : nomem, overflow)
    {
        struct ngb_work *w = ngb_thread_work(t);
#pragma omp for schedule(static)
        for (int i = 0; i < npart; i++)
            pack_density_input(&t->density[i], &P[i]);
        /* static: contiguous groups, mostly the particles this thread packed (hydro.c) */
#pragma omp for schedule(static)
        for (int g = 0; g < t->ngroups; g++) {
            const struct node *group = &t->nodes[t->groups[g]];
            int first = group->start, end = group->start + group->count;
            double radius = 0.0;
            for (int i = first; i < end; i++)
                radius = MAX(radius, SEARCH_MARGIN * P[i].Hsml);
            if (ngb_collect(t, group->centre, group->half, radius, 0, &w->group)) {
                nomem = 1;
                continue;
            }
            for (int i = first; i < end; i++) {
                if (ngb_select(t, &w->group, P[i].Pos, SEARCH_MARGIN * P[i].Hsml, 0, &w->list)) {
                    nomem = 1;
                    continue;
                }
                int status = solve_hsml(P, i, par, t, w);
                if (status == -2) {
                    nomem = 1;
                    continue;
                }
                if (status == -1 && i < failed)
                    failed = i;
                keep_inside(&w->list, P[i].Hsml);
                density_sums(&P[i], t->density, &w->list);
                overflow |= store_gather_list(t, i, &w->list);
            }
        }
    }
    t->gather_ok = !overflow && !nomem;
    tree_update_hmax(t, P); /* the converged h, for the transpose and the force walk */
    if (overflow) { /* walk the tree in the force pass; make room for the next step */
        int most = 0;
        for (int i = 0; i < npart; i++)
            most = MAX(most, t->ngather[i]);
        nomem |= ngb_reserve_gather(t, most + most / 4 + 8);
    } else if (!nomem && ngb_transpose(t))
        nomem = 1;
    if (nomem) {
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
void compute_eos(struct particle *P, int npart, const struct params *par)
{
    double gamma = par->Gamma;
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) shared(P, npart, gamma) \
    schedule(static)
    for (int i = 0; i < npart; i++) {
        struct particle *p = &P[i];
        p->Pressure = p->EntropyPred * pow(p->Density, gamma);
        p->SoundSpeed = sqrt(gamma * p->Pressure / p->Density);
        double adiv = fabs(p->DivVel);
        p->Balsara = adiv / (adiv + p->CurlVel + 1e-4 * p->SoundSpeed / p->Hsml);
    }
}
