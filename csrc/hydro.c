/* hydro.c -- accelerations and entropy (and alpha) rates.
 *
 * Momentum (Springel & Hernquist 2002, eq. 7, with viscosity):
 *   dv_i/dt = -sum_j m_j [ f_i P_i/rho_i^2 grad_i W(r_ij, h_i)
 *                          + f_j P_j/rho_j^2 grad_i W(r_ij, h_j) + Pi_ij grad_i Wbar_ij ]
 * Viscosity (Monaghan 1997) for w_ij = v_ij . rhat_ij < 0:
 *   Pi_ij = -alpha_ij v_sig w_ij / rhobar_ij,  v_sig = (c_i + c_j - 3 w_ij)/2,
 * times the Balsara (1995) switch (F_i + F_j)/2 -- not with CULLEN_DEHNEN, whose alpha
 * has its own shear limiter (cullen_dehnen_alpha).
 * Entropy:  dA_i/dt = (gamma-1)/(2 rho_i^(gamma-1)) sum_j m_j Pi_ij v_ij . grad_i Wbar_ij
 * plus, with AC, Price (2008) conduction  du_i/dt = sum_j m_j/rhobar_ij alpha_c v_sig^u
 * (u_i - u_j) rhat_ij . grad_i Wbar_ij,  v_sig^u = sqrt(|P_i - P_j| / rhobar_ij).
 *
 * With -DIAD the kernel gradients are the integral approach's (Garcia-Senz, Cabezon &
 * Escartin 2012, "IAD0"): f_i grad_i W(r_ij, h_i) becomes A_ij(h_i) = C_i (x_j - x_i)
 * W(r_ij, h_i), f_j grad_i W(r_ij, h_j) becomes A_ij(h_j) = C_j (x_j - x_i) W(r_ij, h_j),
 * C the inverse moment matrix (density.c), and grad_i Wbar_ij the mean of the two:
 * exact gradients of linear fields.  A_ji = -A_ij, so the pair forces still cancel and
 * momentum is conserved to round-off; but A_ij is not along x_ij, so angular momentum
 * is not conserved.  The thermal energy changes by du_i/dt = (P_i/rho_i^2) sum_j m_j
 * v_ij . A_ij(h_i), the work of the pair forces, while the entropy method's adiabatic
 * du_i/dt is P_i/rho_i^2 drho_i/dt = (P_i/rho_i^2) f_i sum_j m_j v_ij . grad_i W(r_ij,
 * h_i); the entropy rate carries the difference, so that the total energy is conserved
 * to the time integration's error.
 *
 * With -DGSPH the pairs are Godunov SPH's instead (gsph.h): the loop, the blocks'
 * geometry (load_lane) and the lane sums below are the same.
 *
 * Gather form: the loop over i writes only particle i, so results do not depend on the
 * thread count.  Each pair term is the same expression seen from i and from j with
 * opposite sign, so momentum is conserved to round-off.
 */
#include <math.h>

#include "kernel.h"
#include "sph.h"

/* Pairs are evaluated LANES at a time: the fields of LANES neighbours are copied into
 * short arrays (a gather, which SSE2 has no instruction for), and one loop over the
 * lanes, vectorised ("omp simd"), does the arithmetic.  Each lane keeps its own sums,
 * added in lane order once a particle is done, so the results depend on LANES but
 * not on the vector width the compiler picks (the SSE2 build and a -march=native build
 * on an AVX-512 machine give the same bits; -ffp-contract=off rules out fused
 * multiply-adds).  Lanes past a particle's last neighbour are wasted.  Measured: in
 * 3-D 8 lanes take the force loop from 4.5 to 3.4 s of an 18 s Sedov run; in 2-D 4
 * lanes gain 2% of a KH run, 2 lanes lose 15%; in 1-D (about 5 neighbours) one lane,
 * i.e. plain scalar sums, is fastest. */
#if DIM == 1
#define LANES 1
#elif DIM == 2
#define LANES 4
#else
#define LANES 8
#endif

static double lane_sum(const double x[LANES])
{
    double sum = 0.0;
    for (int l = 0; l < LANES; l++)
        sum += x[l];
    return sum;
}

static double lane_max(const double x[LANES])
{
    double most = x[0];
    for (int l = 1; l < LANES; l++)
        most = MAX(most, x[l]);
    return most;
}

/* What a block of LANES neighbours j of particle i holds in every scheme; lanes past
 * the last neighbour repeat it with zero mass, which adds nothing to any sum. */
struct block_geometry {
    double dx[DIM][LANES]; /* x_i - x_j */
    double dv[DIM][LANES]; /* v_i - v_j */
    double Mass[LANES];
};

/* Lane l of a block: the l-th of the m neighbours idx[] of particle i into g; returns
 * that neighbour, whose scheme's own fields the caller copies. */
static inline const struct hydro_input *load_lane(const struct hydro_input *in,
                                                  const struct hydro_input *pi, const int *idx,
                                                  int m, int l, struct block_geometry *g)
{
    const struct hydro_input *pj = &in[idx[MIN(l, m - 1)]];
    for (int d = 0; d < DIM; d++) {
        g->dx[d][l] = nearest_image(pi->Pos[d] - pj->Pos[d]);
        g->dv[d][l] = pi->VelPred[d] - pj->VelPred[d];
    }
    g->Mass[l] = l < m ? pj->Mass : 0.0;
    return pj;
}

/* The scheme's pieces of the loop: what else a block of neighbours holds, the pair
 * arithmetic, what a particle sums and its rates at the end. */
#ifdef GSPH
#include "gsph.h" /* Godunov SPH (Inutsuka 2002) */
#else
/* LANES neighbours j of particle i */
struct neighbour_block {
    struct block_geometry geo;
    double Hinv[LANES], DwNorm[LANES], PresTerm[LANES];
    double Density[LANES], SoundSpeed[LANES], Balsara[LANES];
#ifdef IAD
    double GradMatrixW[NSHEAR][LANES];
#endif
#ifdef VARIABLE_ALPHA
    double AlphaPred[LANES];
#endif
#ifdef AC
    double Pressure[LANES];
#endif
};

/* What particle i accumulates, lane by lane. */
struct pair_sums {
    double acc[DIM][LANES];
    double dt_entropy[LANES]; /* viscous heating, in units of A rate times
                                 2 rho^(gamma-1)/(gamma-1) */
    double vsig_max[LANES];
#ifdef AC
    double du_cond[LANES];
#endif
#ifdef IAD
    double work_iad[LANES]; /* sum_j m_j v_ij . A_ij(h_i) */
    double work_sph[LANES]; /* sum_j m_j v_ij . grad_i W(r_ij, h_i) */
#endif
};

/* The m neighbours idx[] (at most LANES used) of particle i into b. */
static void load_block(const struct hydro_input *in, const struct hydro_input *pi,
                       const int *idx, int m, struct neighbour_block *b)
{
    for (int l = 0; l < LANES; l++) {
        const struct hydro_input *pj = load_lane(in, pi, idx, m, l, &b->geo);
        b->Hinv[l] = pj->Hinv;
        b->DwNorm[l] = pj->DwNorm;
        b->PresTerm[l] = pj->PresTerm;
        b->Density[l] = pj->Density;
        b->SoundSpeed[l] = pj->SoundSpeed;
        b->Balsara[l] = pj->Balsara;
#ifdef IAD
        for (int c = 0; c < NSHEAR; c++)
            b->GradMatrixW[c][l] = pj->GradMatrixW[c];
#endif
#ifdef VARIABLE_ALPHA
        b->AlphaPred[l] = pj->AlphaPred;
#endif
#ifdef AC
        b->Pressure[l] = pj->Pressure;
#endif
    }
}

#ifdef IAD
/* Component d of C (x_i - x_j) for lane l of a block, C's components c at
 * cw[c * stride]: the neighbours' GradMatrixW in the block (stride LANES), or i's own
 * (stride 1).  Scalars, no arrays: so the pair loop stays vectorised. */
static inline double matrix_times_dx(const double *cw, int stride,
                                     const struct block_geometry *g, int l, int d)
{
    double sum = 0.0;
    for (int e = 0; e < DIM; e++)
        sum += cw[sym_index(d, e) * stride] * g->dx[e][l];
    return sum;
}
#endif

/* The pairs (i, j) of one block, j != i (r > 0). */
static void add_block(const struct hydro_input *pi, const struct neighbour_block *b,
                      const struct params *par, struct pair_sums *s)
{
#pragma omp simd
    for (int l = 0; l < LANES; l++) {
        double r2 = 0.0;
        for (int d = 0; d < DIM; d++)
            r2 += b->geo.dx[d][l] * b->geo.dx[d][l];
        double r = sqrt(r2);
        double dwi = pi->DwNorm * kernel_shape_deriv(r * pi->Hinv);
#ifndef IAD
        double dwj = b->DwNorm[l] * kernel_shape_deriv(r * b->Hinv[l]);
        double dwbar = 0.5 * (dwi + dwj);
#endif
        double rinv = 1.0 / r;
        double w = 0.0;
        for (int d = 0; d < DIM; d++)
            w += b->geo.dv[d][l] * b->geo.dx[d][l];
        w *= rinv;

        /* approach speed -min(0, w), by arithmetic: a branch on the sign of w would be
         * mispredicted half the time */
        double approach = positive_part(-w);
        double vsig = pi->SoundSpeed + b->SoundSpeed[l] + 3.0 * approach;
        s->vsig_max[l] = MAX(s->vsig_max[l], vsig);

        double rhobar_inv = 2.0 / (pi->Density + b->Density[l]);
#ifdef VARIABLE_ALPHA
        double alpha = 0.5 * (pi->AlphaPred + b->AlphaPred[l]);
#else
        double alpha = par->ArtBulkViscConst;
#endif
#ifdef CULLEN_DEHNEN
        double visc = alpha * 0.5 * vsig * approach * rhobar_inv;
#else
        double balsara = 0.5 * (pi->Balsara + b->Balsara[l]);
        double visc = alpha * 0.5 * vsig * approach * rhobar_inv * balsara;
#endif

#ifdef IAD
        /* A_ij(h_i) = -C_i (x_i - x_j) W(r_ij, h_i), the same with h_j, and their mean */
        double wi = kernel_shape(r * pi->Hinv), wj = kernel_shape(r * b->Hinv[l]);
        double ti = pi->PresTerm + 0.5 * visc, tj = b->PresTerm[l] + 0.5 * visc;
        double abar_dv = 0.0, ai_dv = 0.0, abar_dx = 0.0;
        for (int d = 0; d < DIM; d++) {
            double ai = -wi * matrix_times_dx(pi->GradMatrixW, 1, &b->geo, l, d);
            double aj = -wj * matrix_times_dx(&b->GradMatrixW[0][l], LANES, &b->geo, l, d);
            s->acc[d][l] -= b->geo.Mass[l] * (ti * ai + tj * aj);
            double abar = 0.5 * (ai + aj);
            abar_dv += abar * b->geo.dv[d][l];
            abar_dx += abar * b->geo.dx[d][l];
            ai_dv += ai * b->geo.dv[d][l];
        }
        s->dt_entropy[l] += b->geo.Mass[l] * visc * abar_dv;
        s->work_iad[l] += b->geo.Mass[l] * ai_dv;
        s->work_sph[l] += b->geo.Mass[l] * dwi * w;
#ifdef AC
        double dwbar = abar_dx * rinv; /* rhat_ij . Abar_ij in place of dWbar/dr */
#endif
#else
        double fac = b->geo.Mass[l] * (pi->PresTerm * dwi + b->PresTerm[l] * dwj + visc * dwbar) * rinv;
        for (int d = 0; d < DIM; d++)
            s->acc[d][l] -= fac * b->geo.dx[d][l];
        s->dt_entropy[l] += b->geo.Mass[l] * visc * w * dwbar;
#endif

#ifdef AC
        double ui = pi->Pressure / pi->Density, uj = b->Pressure[l] / b->Density[l]; /* (gamma-1) u */
        double vsig_u = sqrt(fabs(pi->Pressure - b->Pressure[l]) * rhobar_inv);
        s->du_cond[l] += b->geo.Mass[l] * rhobar_inv * par->ArtBulkCondConst * vsig_u * (ui - uj) * dwbar;
#endif
    }
}

/* Morris & Monaghan (1997): dalpha/dt = -(alpha - MinAlpha)/tau
 * + max(0, -div v)(ArtBulkViscConst - alpha),  tau = ViscDecayLength h / c. */
#ifdef REDUCEVISC
static inline double alpha_rate(const struct particle *p, const struct params *par)
{
    double tau = par->ViscDecayLength * p->Hsml / p->SoundSpeed;
    return -(p->AlphaPred - par->MinAlpha) / tau +
           MAX(0.0, -p->DivVel) * (par->ArtBulkViscConst - p->AlphaPred);
}
#endif

#ifdef CULLEN_DEHNEN
/* Cullen & Dehnen (2010)'s shear limiter xi = |div v|^2 / (|div v|^2 + tr(S S^T)),
 * S the traceless symmetric part of the velocity gradient (without their (1 - R)^4
 * factor): 1 in pure compression, 0 in pure shear, where the Balsara switch needs a
 * curl larger than the noise of div v. */
static double shear_limiter(const double g[DIM * DIM], double div)
{
    double shear = 0.0;
    for (int a = 0; a < DIM; a++)
        for (int b = 0; b < DIM; b++) {
            double s = 0.5 * (g[a * DIM + b] + g[b * DIM + a]) - (a == b ? div / DIM : 0.0);
            shear += s * s;
        }
    double div2 = div * div;
    return div2 > 0.0 ? div2 / (div2 + shear) : 0.0;
}

/* Cullen & Dehnen (2010): the shock indicator A = xi max(0, -d(div v)/dt),
 * d(div v)/dt from div v at the particle's last two force evaluations, `elapsed` apart
 * (as SPHENIX); alpha_loc = alpha_max h^2 A / (c^2 + h^2 A) with h the kernel's support
 * radius and c the sound speed (as Phantom, which uses its own h, half of the cubic
 * spline's support); alpha jumps up to alpha_loc, or decays towards max(alpha_loc,
 * MinAlpha) as exp(-elapsed/tau), tau = ViscDecayLength h / c. */
static double cullen_dehnen_alpha(const struct particle *p, const struct params *par,
                                  double elapsed)
{
    double rate = (p->DivVel - p->DivVelLast) / elapsed, h2 = p->Hsml * p->Hsml;
    double a = shear_limiter(p->VelGrad, p->DivVel) * MAX(0.0, -rate), c2 = p->SoundSpeed * p->SoundSpeed;
    double alpha_loc = a > 0.0 ? par->ArtBulkViscConst * h2 * a / (c2 + h2 * a) : 0.0;
    if (alpha_loc >= p->Alpha)
        return alpha_loc;
    double floor = MAX(alpha_loc, par->MinAlpha);
    if (p->Alpha <= floor)
        return floor;
    double tau = par->ViscDecayLength * p->Hsml / p->SoundSpeed;
    return floor + (p->Alpha - floor) * exp(-elapsed / tau);
}

/* The switch of the particles of the present update, from their density pass's
 * velocity gradient (div v its trace, density.c), before the force pass reads their
 * alpha; `first` (the start's forces) only records div v and the time. */
void update_viscosity_switch(struct particle *P, int npart, const struct params *par,
                             const struct tree *t, double time, int first)
{
    const unsigned char *marks = active_marks(t);
#pragma omp parallel for if (npart > PARALLEL_MIN) default(none) \
    shared(P, npart, par, marks, time, first) schedule(static)
    for (int i = 0; i < npart; i++) {
        struct particle *p = &P[i];
        if (!is_marked(marks, i))
            continue;
        double elapsed = time - p->TimeLast;
        if (!first && elapsed > 0.0)
            p->Alpha = cullen_dehnen_alpha(p, par, elapsed);
        p->DivVelLast = p->DivVel;
        p->TimeLast = time;
    }
}
#endif

/* Pack what the force loop reads of particle i, with its divisions done. */
static void pack_hydro_input(struct hydro_input *in, const struct particle *p)
{
    for (int d = 0; d < DIM; d++) {
        in->Pos[d] = p->Pos[d];
        in->VelPred[d] = p->VelPred[d];
    }
    in->Hinv = 1.0 / p->Hsml;
    in->DwNorm = kernel_deriv_norm(p->Hsml);
#ifdef IAD
    in->PresTerm = p->Pressure / (p->Density * p->Density); /* no grad-h factor */
    double norm = KERNEL_NORM / pow_dim(p->Hsml);
    for (int c = 0; c < NSHEAR; c++)
        in->GradMatrixW[c] = norm * p->GradMatrix[c];
#else
    in->PresTerm = p->DhsmlDensityFactor * p->Pressure / (p->Density * p->Density);
#endif
    in->Density = p->Density;
    in->SoundSpeed = p->SoundSpeed;
    in->Balsara = p->Balsara;
    in->Mass = p->Mass;
#ifdef REDUCEVISC
    in->AlphaPred = p->AlphaPred;
#endif
#ifdef CULLEN_DEHNEN
    in->AlphaPred = p->Alpha; /* set before this pass (update_viscosity_switch) */
#endif
#ifdef AC
    in->Pressure = p->Pressure;
#endif
#ifdef INDIVIDUAL_TIMESTEPS
    in->TimeBin = p->TimeBin;
#endif
}

static void start_sums(struct pair_sums *s, const struct hydro_input *pi)
{
    for (int l = 0; l < LANES; l++) {
        for (int d = 0; d < DIM; d++)
            s->acc[d][l] = 0.0;
        s->dt_entropy[l] = 0.0;
        s->vsig_max[l] = 2.0 * pi->SoundSpeed;
#ifdef AC
        s->du_cond[l] = 0.0;
#endif
#ifdef IAD
        s->work_iad[l] = 0.0;
        s->work_sph[l] = 0.0;
#endif
    }
}

/* Particle i's rates from its lane sums. */
static void finish_rates(struct particle *p, const struct pair_sums *s, const struct params *par)
{
    double gm1 = par->Gamma - 1.0;
    for (int d = 0; d < DIM; d++)
        p->Acc[d] = lane_sum(s->acc[d]);
    double rho_gm1 = pow(p->Density, gm1);
    /* dA = (gamma-1)/rho^(gamma-1) du */
    p->DtEntropy = 0.5 * gm1 / rho_gm1 * lane_sum(s->dt_entropy);
#ifdef AC
    p->DtEntropy += lane_sum(s->du_cond) / rho_gm1; /* du_cond carries its (gamma-1) */
#endif
#ifdef IAD
    /* the pair forces' work on i's gas less what the entropy equation already gives it,
     * du = P/rho^2 drho (see the header) */
    double work = lane_sum(s->work_iad) - p->DhsmlDensityFactor * lane_sum(s->work_sph);
    p->DtEntropy += gm1 / rho_gm1 * p->Pressure / (p->Density * p->Density) * work;
#endif
    p->MaxSignalVel = lane_max(s->vsig_max);
#ifdef REDUCEVISC
    p->DtAlpha = alpha_rate(p, par);
#endif
}

/* Standard SPH's pairs read nothing that needs the neighbours' packed inputs. */
static inline int complete_inputs(struct particle *P, struct hydro_input *in,
                                  const struct tree *t, struct ngb_work *w)
{
    (void)P, (void)in, (void)t, (void)w;
    return 0;
}
#endif /* GSPH */

/* The indices of block k (neighbours k .. k + m - 1) of the gather list followed by
 * the one-sided list: a pointer into one of them, or, for the block where the gather
 * list ends, a copy in stitch[]. */
static inline const int *block_indices(const int *gather, int ngather, const int *scatter,
                                       int k, int m, int stitch[LANES])
{
    if (k + m <= ngather)
        return gather + k;
    if (k >= ngather)
        return scatter + (k - ngather);
    for (int l = 0; l < m; l++)
        stitch[l] = k + l < ngather ? gather[k + l] : scatter[k + l - ngather];
    return stitch;
}

/* Acceleration, entropy rate and signal velocity of particle i from its force
 * neighbours: the ngather of its gather list, then the nscatter one-sided ones (i
 * not among them), in blocks of LANES. */
static void force_on(struct particle *p, const struct hydro_input *in, int i,
                     const int *gather, int ngather, const int *scatter, int nscatter,
                     const struct params *par)
{
    struct pair_sums s;
    struct neighbour_block b;
    int n = ngather + nscatter, stitch[LANES];
    start_sums(&s, &in[i]);
    for (int k = 0; k < n; k += LANES) {
        int m = MIN(LANES, n - k);
        load_block(in, &in[i], block_indices(gather, ngather, scatter, k, m, stitch), m, &b);
        add_block(&in[i], &b, par, &s);
    }
    finish_rates(p, &s, par);
}

/* Remove particle i from its own neighbour list (the tree walk finds it too). */
static void drop_self(struct ngb_list *list, int i)
{
    int n = 0;
    for (int k = 0; k < list->n; k++)
        if (list->idx[k] != i)
            list->idx[n++] = list->idx[k];
    list->n = n;
}

/* Gather + scatter neighbours (r < max(h_i, h_j)): particle i's gather list and the
 * one-sided rest from the transpose (tree.c), or, when a gather list overflowed,
 * from the tree, collected once per group.  With individual steps, of the active
 * particles only (the rows of the lists, sph.h), whose lists include their sleeping
 * one-sided neighbours (density.c). */
int compute_hydro_force(struct particle *P, int npart, const struct params *par,
                        const struct tree *t)
{
    struct hydro_input *in = t->hydro;
    int nomem = 0;
#pragma omp parallel if (npart > PARALLEL_MIN) default(none) shared(P, npart, par, t, in) \
    reduction(| : nomem)
    {
        struct ngb_work *w = ngb_thread_work(t);
        const int limit = limiting(t);
#pragma omp for schedule(static)
        for (int i = 0; i < npart; i++)
            if (is_current(t, i)) /* the others are not read */
                pack_hydro_input(&in[i], &P[i]);
        if (complete_inputs(P, in, t, w))
            nomem = 1;
        if (t->gather_ok) {
            /* static, as the packing: each thread takes the half of the particles (in
             * tree order) that it packed, so most of what it reads is in its own cache.
             * Dynamic chunks had the threads read each other's cache lines: 3% slower
             * in 2-D, 8% in 1-D, the same in 3-D: in the three scenes the halves of the
             * tree order carry about the same work. */
#pragma omp for schedule(static)
            for (int k = 0; k < force_rows(t); k++) {
                int i = row_particle(t, k), ngather = stored_neighbours(t, i);
                const int *gather = t->gather + t->gather_start[i];
                const int *scatter = &t->scatter[t->scatter_start[k]];
                int nscatter = t->scatter_start[k + 1] - t->scatter_start[k];
                force_on(&P[i], in, i, gather, ngather, scatter, nscatter, par);
                if (limit)
                    limit_neighbours(t, P, i, gather, ngather, scatter, nscatter, par);
            }
        } else {
#pragma omp for schedule(dynamic, 2)
            for (int g = 0; g < t->ngroups; g++) {
                const struct node *group = &t->nodes[t->groups[g]];
                const unsigned char *marks = active_marks(t);
                if (!group_has_marked(marks, group))
                    continue;
                double centre[DIM], half[DIM], hmax;
                marked_bounds(t, marks, group, centre, half, &hmax);
                if (ngb_collect(t, centre, half, hmax, REACH_SCATTER, &w->group)) {
                    nomem = 1;
                    continue;
                }
                for (int i = group->start; i < group->start + group->count; i++) {
                    if (!is_marked(marks, i))
                        continue;
                    if (ngb_select(t, &w->group, P[i].Pos, P[i].Hsml, REACH_SCATTER,
                                   &w->list)) {
                        nomem = 1;
                        break;
                    }
                    drop_self(&w->list, i);
                    force_on(&P[i], in, i, w->list.idx, w->list.n, NULL, 0, par);
                    if (limit)
                        limit_neighbours(t, P, i, w->list.idx, w->list.n, NULL, 0, par);
                }
            }
        }
    }
    return nomem ? -1 : 0;
}
