/* hydro.c -- accelerations and entropy (and alpha) rates.
 *
 * Momentum (Springel & Hernquist 2002, eq. 7, with viscosity):
 *   dv_i/dt = -sum_j m_j [ f_i P_i/rho_i^2 grad_i W(r_ij, h_i)
 *                          + f_j P_j/rho_j^2 grad_i W(r_ij, h_j) + Pi_ij grad_i Wbar_ij ]
 * Viscosity (Monaghan 1997) for w_ij = v_ij . rhat_ij < 0:
 *   Pi_ij = -alpha_ij v_sig w_ij / rhobar_ij,  v_sig = (c_i + c_j - 3 w_ij)/2,
 * times the Balsara (1995) switch (F_i + F_j)/2.
 * Entropy:  dA_i/dt = (gamma-1)/(2 rho_i^(gamma-1)) sum_j m_j Pi_ij v_ij . grad_i Wbar_ij
 * plus, with AC, Price (2008) conduction  du_i/dt = sum_j m_j/rhobar_ij alpha_c v_sig^u
 * (u_i - u_j) rhat_ij . grad_i Wbar_ij,  v_sig^u = sqrt(|P_i - P_j| / rhobar_ij).
 *
 * Gather form: the loop over i writes only particle i, so results do not depend on the
 * thread count.  Each pair term is the same expression seen from i and from j with
 * opposite sign, so momentum is conserved to round-off.
 */
#include <math.h>

#include "kernel.h"
#include "sph.h"

/* The part of one pair's interaction that particle i accumulates. */
struct pair_sums {
    double acc[DIM];
    double dt_entropy; /* viscous heating, in units of A rate times 2 rho^(gamma-1)/(gamma-1) */
    double vsig_max;
#ifdef AC
    double du_cond;
#endif
};

static inline double viscosity_alpha(const struct hydro_input *pi, const struct hydro_input *pj,
                                     const struct params *par)
{
#ifdef REDUCEVISC
    (void)par;
    return 0.5 * (pi->AlphaPred + pj->AlphaPred);
#else
    (void)pi;
    (void)pj;
    return par->ArtBulkViscConst;
#endif
}

/* Pair (i, j) at separation dx = x_i - x_j, distance r > 0. */
static inline void hydro_pair(const struct hydro_input *pi, const struct hydro_input *pj,
                              const double dx[DIM], double r, const struct params *par,
                              struct pair_sums *s)
{
    double dwi = pi->DwNorm * kernel_shape_deriv(r * pi->Hinv);
    double dwj = pj->DwNorm * kernel_shape_deriv(r * pj->Hinv);
    double dwbar = 0.5 * (dwi + dwj), rinv = 1.0 / r;
    double w = 0.0;
    for (int d = 0; d < DIM; d++)
        w += (pi->VelPred[d] - pj->VelPred[d]) * dx[d];
    w *= rinv;

    /* approach speed -min(0, w), by arithmetic: a branch on the sign of w would be
     * mispredicted half the time */
    double approach = positive_part(-w);
    double vsig = pi->SoundSpeed + pj->SoundSpeed + 3.0 * approach;
    s->vsig_max = MAX(s->vsig_max, vsig);

    double rhobar_inv = 2.0 / (pi->Density + pj->Density);
    double balsara = 0.5 * (pi->Balsara + pj->Balsara);
    double visc = viscosity_alpha(pi, pj, par) * 0.5 * vsig * approach * rhobar_inv * balsara;

    double fac = pj->Mass * (pi->PresTerm * dwi + pj->PresTerm * dwj + visc * dwbar) * rinv;
    for (int d = 0; d < DIM; d++)
        s->acc[d] -= fac * dx[d];
    s->dt_entropy += pj->Mass * visc * w * dwbar;

#ifdef AC
    double ui = pi->Pressure / pi->Density, uj = pj->Pressure / pj->Density; /* (gamma-1) u */
    double vsig_u = sqrt(fabs(pi->Pressure - pj->Pressure) * rhobar_inv);
    s->du_cond += pj->Mass * rhobar_inv * par->ArtBulkCondConst * vsig_u * (ui - uj) * dwbar;
#endif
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

/* Pack what the force loop reads of particle i, with its divisions done. */
static void pack_hydro_input(struct hydro_input *in, const struct particle *p)
{
    for (int d = 0; d < DIM; d++) {
        in->Pos[d] = p->Pos[d];
        in->VelPred[d] = p->VelPred[d];
    }
    in->Hinv = 1.0 / p->Hsml;
    in->DwNorm = kernel_deriv_norm(p->Hsml);
    in->PresTerm = p->DhsmlDensityFactor * p->Pressure / (p->Density * p->Density);
    in->Density = p->Density;
    in->SoundSpeed = p->SoundSpeed;
    in->Balsara = p->Balsara;
    in->Mass = p->Mass;
#ifdef REDUCEVISC
    in->AlphaPred = p->AlphaPred;
#endif
#ifdef AC
    in->Pressure = p->Pressure;
#endif
}

/* Add the pairs of particle i with the n neighbours idx[] (skipping i itself). */
static void add_pairs(const struct hydro_input *in, int i, const int *idx, int n,
                      const struct params *par, struct pair_sums *sums)
{
    const struct hydro_input *pi = &in[i];
    /* a local copy: *sums might alias the doubles of in[] for all the compiler knows,
     * which would make it store and reload every sum at every pair */
    struct pair_sums local = *sums, *s = &local;
    for (int k = 0; k < n; k++) {
        int j = idx[k];
        if (j == i)
            continue;
        const struct hydro_input *pj = &in[j];
        double dx[DIM], r2 = 0.0;
        for (int d = 0; d < DIM; d++) {
            dx[d] = nearest_image(pi->Pos[d] - pj->Pos[d]);
            r2 += dx[d] * dx[d];
        }
        hydro_pair(pi, pj, dx, sqrt(r2), par, s);
    }
    *sums = local;
}

/* Acceleration, entropy rate and signal velocity of particle i from its sums. */
static void finish_particle(struct particle *p, const struct pair_sums *s,
                            const struct params *par)
{
    double gm1 = par->Gamma - 1.0;
    for (int d = 0; d < DIM; d++)
        p->Acc[d] = s->acc[d];
    double rho_gm1 = pow(p->Density, gm1);
    p->DtEntropy = 0.5 * gm1 / rho_gm1 * s->dt_entropy; /* dA = (gamma-1)/rho^(gamma-1) du */
#ifdef AC
    p->DtEntropy += s->du_cond / rho_gm1; /* du_cond carries its (gamma-1) */
#endif
    p->MaxSignalVel = s->vsig_max;
#ifdef REDUCEVISC
    p->DtAlpha = alpha_rate(p, par);
#endif
}

/* Gather + scatter neighbours (r < max(h_i, h_j)): particle i's gather list and the
 * one-sided rest from the transpose (tree.c), or, when a gather list overflowed,
 * from the tree, collected once per group. */
int compute_hydro_force(struct particle *P, int npart, const struct params *par,
                        const struct tree *t)
{
    struct hydro_input *in = t->hydro;
    int nomem = 0;
#pragma omp parallel if (npart > PARALLEL_MIN) default(none) shared(P, npart, par, t, in) \
    reduction(| : nomem)
    {
        struct ngb_work *w = ngb_thread_work(t);
#pragma omp for schedule(static)
        for (int i = 0; i < npart; i++)
            pack_hydro_input(&in[i], &P[i]);
        if (t->gather_ok) {
            /* static, as the packing: each thread takes the half of the particles (in
             * tree order) that it packed, so most of what it reads is in its own cache.
             * Dynamic chunks had the threads read each other's cache lines: 3% slower
             * in 2-D, 8% in 1-D, the same in 3-D: in the three scenes the halves of the
             * tree order carry about the same work. */
#pragma omp for schedule(static)
            for (int i = 0; i < npart; i++) {
                struct pair_sums s = {{0.0}, 0.0, 2.0 * in[i].SoundSpeed};
                add_pairs(in, i, &t->gather[(size_t)i * t->gather_cap], t->ngather[i], par, &s);
                add_pairs(in, i, &t->scatter[t->scatter_start[i]],
                          t->scatter_start[i + 1] - t->scatter_start[i], par, &s);
                finish_particle(&P[i], &s, par);
            }
        } else {
#pragma omp for schedule(dynamic, 2)
            for (int g = 0; g < t->ngroups; g++) {
                const struct node *group = &t->nodes[t->groups[g]];
                if (ngb_collect(t, group->centre, group->half, group->hmax, 1, &w->group)) {
                    nomem = 1;
                    continue;
                }
                for (int i = group->start; i < group->start + group->count; i++) {
                    if (ngb_select(t, &w->group, P[i].Pos, P[i].Hsml, 1, &w->list)) {
                        nomem = 1;
                        break;
                    }
                    struct pair_sums s = {{0.0}, 0.0, 2.0 * in[i].SoundSpeed};
                    add_pairs(in, i, w->list.idx, w->list.n, par, &s);
                    finish_particle(&P[i], &s, par);
                }
            }
        }
    }
    return nomem ? -1 : 0;
}
