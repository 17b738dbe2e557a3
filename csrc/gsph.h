/* gsph.h -- Godunov SPH (Inutsuka 2002, JCP 179, 238): the scheme's pieces of the
 * force loop of hydro.c in a -DGSPH build, called by hydro.c's pair loop in place of
 * the standard SPH ones (the loop, the blocks' geometry, load_lane, and the lane sums
 * are shared).
 *
 * Each pair (i, j) is a 1-D Riemann problem along e = (x_i - x_j)/r at the midpoint:
 * j is its left state, i its right, each reconstructed to the midpoint from the
 * particle's gradients; its solution p*, u* (u* along e) gives the force and the work:
 *
 *   dv_i/dt = -sum_j m_j p*_ij g_ij e,     du_i/dt = sum_j m_j p*_ij (v_i . e - u*_ij) g_ij,
 *   g_ij = f_i V2_ij(h_i) W'(r, h_i) + f_j V2_ij(h_j) W'(r, h_j),
 *
 * W' = dW/dr <= 0, f the grad-h factor.  g_ij and p*_ij are the same seen from i and
 * from j, e and u* change sign, so momentum is conserved to round-off and
 * sum_i m_i (v_i . dv_i/dt + du_i/dt) = 0: energy too, up to the time integration.
 * No artificial viscosity: the dissipation at a shock is the Riemann solver's.
 *
 * Choices, and why:
 * - The pair kernel.  Inutsuka's gradient term is W(r, sqrt(2) h), the convolution of
 *   his Gaussian W(h) with itself.  The cubic spline's self-convolution has no closed
 *   form; the spline at sqrt(2) h has its variance (twice the kernel's) but needs
 *   neighbours out to sqrt(2) max(h_i, h_j), 2^(D/2) times the pairs.  The pair kernel
 *   here is the density kernel itself, W(r, h), over the standard force's neighbours
 *   (r < max(h_i, h_j)), as PySPH's GSPH uses its kernels; with the factor f, GSPH is
 *   the grad-h SPH of Springel & Hernquist (2002) where p* = P and V2 = 1/rho^2, so
 *   that a smooth adiabatic flow makes no entropy.
 * - The specific volume V = 1/rho between the particles: Inutsuka's linear
 *   interpolation V(s) = D + C s, C = (V_i - V_j)/r, D = (V_i + V_j)/2, averaged over
 *   the product of the two kernels: V2_ij(h) = D^2 + C^2 l^2.  For his Gaussians
 *   l^2 = h^2/4, the variance of the product; here l^2 = sigma_D^2 h^2/4, sigma_D^2 h^2
 *   the per-axis variance of the pair kernel (1/12, 31/392, 3/40 of h^2 in 1-, 2-, 3-D),
 *   as if it were his W(sqrt(2) h).  His cubic interpolation, the Hermite cubic
 *   V(s) = A s^3 + B s^2 + C s + D through V_j, V_i with the slopes -(grad rho . e)/rho^2
 *   at s = -r/2, r/2, gives V2 = D^2 + (2BD + C^2) l^2 + 3 (2AC + B^2) l^4 + 15 A^2 l^6;
 *   measured (docs/validation.md, "Tried, and not kept"), it lowers the tube's L1 errors by 11-24% but
 *   raises the Sedov blast's L1 of v_r by 26% and of P by 32% (21% and 23% with
 *   monotone slopes), so the linear form is kept.
 * - Reconstruction: q_L = q_j + (dq/ds)_j r/2, q_R = q_i - (dq/ds)_i r/2 for rho, P
 *   and the velocity along e, with Inutsuka's monotonicity constraint (no velocity
 *   slopes where the two differ in sign; first order for all three where the pair
 *   approaches faster than min(c_i, c_j)/3, a shock) and the minmod bound of MUSCL
 *   schemes: each state stays between its particle's value and the pair's mean, so no
 *   pair makes a new extremum or turns its jump around.  Measured on the tube (Ngrid
 *   400, Nngb 4): Inutsuka's constraint alone gives L1 rho, v, P 6.7e-3, 1.1e-2,
 *   8.4e-3, and its states extrapolated from the one-sided gradients at the free ends
 *   drain the end particle's entropy below zero before t = 0.1 at Nngb 6 and 10; with
 *   the bound 5.6e-3, 9.1e-3, 6.3e-3 and no such failure.  A weaker bound (each state
 *   between the two particles' values) let states cross at the edge of the Sedov blast
 *   (P 1e-6 against 1) and gave negative pressures.  The states are positive, being
 *   between positive values.  They are those at the force time: the kick-drift-kick
 *   leapfrog centres each force on its kick by itself, so Inutsuka's shift of the
 *   states by c dt/2 towards the half step (his integrator is not a leapfrog) is not
 *   made (tried: the errors grow), and the forces depend on the state alone.
 * - The gradients (gradients_of) are SPH differences, (1/rho_i) sum_j m_j (q_j - q_i)
 *   grad_i W(r_ij, h_i), which vanish for a constant field on any particle arrangement;
 *   they need the neighbours' densities and pressures, so they are a pass of their own
 *   after the density pass, over the gather lists it stored (no tree walk).
 * - The time step is the standard one, dt_i = CourantFac h_i / max_j (c_i + c_j
 *   - 3 min(0, w_ij)) (timestep.c), Monaghan's (1997) signal velocity, his estimate of
 *   the pair's Riemann wave speeds, so MaxSignalVel is summed here as in hydro.c.  The
 *   sound-crossing and compression limits min(h/c, 1/|div v|) with which GANDALF runs
 *   Inutsuka's scheme let the 1-D tube blow up at CourantFac 0.25 with Nngb 4 and at
 *   0.3 with Nngb 5 (energy growing without bound); this one keeps it stable to
 *   CourantFac 1.
 * - The thermal variable stays the entropy A = P/rho^gamma, so that snapshots, restarts
 *   and the health checks are those of every build: the energy equation becomes
 *       dA_i/dt = (gamma - 1)/rho_i^(gamma - 1) (du_i/dt - P_i/rho_i^2 drho_i/dt),
 *   drho_i/dt = -f_i rho_i (div v)_i the exact rate of the SPH density, so that
 *   u = A rho^(gamma-1)/(gamma-1) changes at Inutsuka's du_i/dt.
 */
#ifndef GSPH_H
#define GSPH_H

#include <float.h>
#include <math.h>

#include "kernel.h"
#include "riemann.h"
#include "sph.h"

/* sigma_D^2 / 4: l^2 / h^2 of the specific-volume interpolation (see above) */
#if DIM == 1
#define VOLUME_SPREAD (1.0 / 48.0)
#elif DIM == 2
#define VOLUME_SPREAD (31.0 / 1568.0)
#else
#define VOLUME_SPREAD (3.0 / 160.0)
#endif

/* e . S . e for the symmetric velocity gradient S stored as in sph.h (Shear). */
static inline double along_axis(const double s[NSHEAR], const double e[DIM])
{
#if DIM == 1
    return s[0] * e[0] * e[0];
#elif DIM == 2
    return s[0] * e[0] * e[0] + s[1] * e[1] * e[1] + 2.0 * s[2] * e[0] * e[1];
#else
    return s[0] * e[0] * e[0] + s[1] * e[1] * e[1] + s[2] * e[2] * e[2] +
           2.0 * (s[3] * e[0] * e[1] + s[4] * e[0] * e[2] + s[5] * e[1] * e[2]);
#endif
}

/* LANES neighbours j of particle i */
struct neighbour_block {
    struct block_geometry geo;
    double Hinv[LANES], ForceNorm[LANES], Volume[LANES], VolumeSpread[LANES];
    double Density[LANES], Pressure[LANES], SoundSpeed[LANES];
    double GradDensity[DIM][LANES], GradPressure[DIM][LANES];
    double Shear[LANES][NSHEAR];
};

/* What particle i accumulates, lane by lane. */
struct pair_sums {
    double acc[DIM][LANES];
    double du[LANES]; /* du/dt of Inutsuka's energy equation */
    double vsig_max[LANES];
};

/* The m neighbours idx[] (at most LANES used) of particle i into b. */
static void load_block(const struct hydro_input *in, const struct hydro_input *pi,
                       const int *idx, int m, struct neighbour_block *b)
{
    for (int l = 0; l < LANES; l++) {
        const struct hydro_input *pj = load_lane(in, pi, idx, m, l, &b->geo);
        for (int d = 0; d < DIM; d++) {
            b->GradDensity[d][l] = pj->GradDensity[d];
            b->GradPressure[d][l] = pj->GradPressure[d];
        }
        for (int k = 0; k < NSHEAR; k++)
            b->Shear[l][k] = pj->Shear[k];
        b->Hinv[l] = pj->Hinv;
        b->ForceNorm[l] = pj->ForceNorm;
        b->Volume[l] = pj->Volume;
        b->VolumeSpread[l] = pj->VolumeSpread;
        b->Density[l] = pj->Density;
        b->Pressure[l] = pj->Pressure;
        b->SoundSpeed[l] = pj->SoundSpeed;
    }
}

/* A particle's state reconstructed to the midpoint, q, kept between its own value and
 * the pair's mean: the slope is at most the pair's difference (minmod). */
static inline double towards(double q, double own, double other)
{
    double mean = 0.5 * (own + other);
    return MIN(MAX(q, MIN(own, mean)), MAX(own, mean));
}

/* One side of a pair's Riemann problem, at the midpoint. */
struct riemann_side_state {
    double rho, u, p, c;
};

static inline struct riemann_side_state side_state(double rho, double u, double p,
                                                   double gamma)
{
    struct riemann_side_state s = {rho, u, p, sqrt(gamma * p / rho)};
    return s;
}

/* The pairs (i, j) of one block, j != i (r > 0).  The Riemann problem is solved in the
 * pair's frame, where j moves at -w/2 and i at +w/2 along e: seen from j it is the
 * mirror image, bit for bit, so p* is the same from both sides and the pair's forces
 * cancel exactly; and a uniform motion of the gas changes no bit of it. */
static void add_block(const struct hydro_input *pi, const struct neighbour_block *b,
                      const struct params *par, struct pair_sums *s)
{
    struct riemann_gas gas = riemann_gas(par->Gamma);
    for (int l = 0; l < LANES; l++) {
        double r2 = 0.0;
        for (int d = 0; d < DIM; d++)
            r2 += b->geo.dx[d][l] * b->geo.dx[d][l];
        double r = sqrt(r2), rinv = 1.0 / r, e[DIM], w = 0.0;
        double rho_i = 0.0, rho_j = 0.0, p_i = 0.0, p_j = 0.0; /* slopes along e */
        for (int d = 0; d < DIM; d++) {
            e[d] = b->geo.dx[d][l] * rinv;
            w += b->geo.dv[d][l] * e[d];
            rho_i += pi->GradDensity[d] * e[d];
            rho_j += b->GradDensity[d][l] * e[d];
            p_i += pi->GradPressure[d] * e[d];
            p_j += b->GradPressure[d][l] * e[d];
        }
        double v_i = along_axis(pi->Shear, e), v_j = along_axis(b->Shear[l], e);
        double approach = positive_part(-w);
        s->vsig_max[l] = MAX(s->vsig_max[l], pi->SoundSpeed + b->SoundSpeed[l] + 3.0 * approach);

        /* Inutsuka's monotonicity constraint; half = the way to the midpoint */
        double half = 0.5 * r;
        if (3.0 * approach > MIN(pi->SoundSpeed, b->SoundSpeed[l]))
            half = 0.0; /* a shock between them: first order */
        else if (v_i * v_j < 0.0)
            v_i = v_j = 0.0;
        double rho_l = b->Density[l], p_l = b->Pressure[l], u_l = -0.5 * w; /* j */
        double rho_r = pi->Density, p_r = pi->Pressure, u_r = 0.5 * w;       /* i */
        struct riemann_side_state left = side_state(
            towards(rho_l + rho_j * half, rho_l, rho_r), towards(u_l + v_j * half, u_l, u_r),
            towards(p_l + p_j * half, p_l, p_r), gas.gamma);
        struct riemann_side_state right = side_state(
            towards(rho_r - rho_i * half, rho_r, rho_l), towards(u_r - v_i * half, u_r, u_l),
            towards(p_r - p_i * half, p_r, p_l), gas.gamma);
        double p_star, u_star;
        riemann_pair(left.rho, left.u, left.p, left.c, right.rho, right.u, right.p, right.c,
                     &gas, &p_star, &u_star);

        /* V2_ij(h) = D^2 + C^2 l(h)^2, linear interpolation of 1/rho */
        double c = (pi->Volume - b->Volume[l]) * rinv, dm = 0.5 * (pi->Volume + b->Volume[l]);
        double dwi = pi->ForceNorm * kernel_shape_deriv(r * pi->Hinv);
        double dwj = b->ForceNorm[l] * kernel_shape_deriv(r * b->Hinv[l]);
        double g = (dm * dm + c * c * pi->VolumeSpread) * dwi +
                   (dm * dm + c * c * b->VolumeSpread[l]) * dwj;
        double fac = b->geo.Mass[l] * p_star * g;
        for (int d = 0; d < DIM; d++)
            s->acc[d][l] -= fac * e[d];
        s->du[l] += fac * (u_r - u_star); /* v_i . e - u* */
    }
}

#ifdef INDIVIDUAL_TIMESTEPS
/* Copy the gradients between a particle and its packed input: a particle keeps those
 * of its last update while it sleeps (sph.h), for its active neighbours' pairs. */
#define COPY_GRADIENTS(to, from)                                                         \
    do {                                                                                 \
        for (int d = 0; d < DIM; d++) {                                                  \
            (to)->GradDensity[d] = (from)->GradDensity[d];                               \
            (to)->GradPressure[d] = (from)->GradPressure[d];                             \
        }                                                                                \
        for (int k = 0; k < NSHEAR; k++)                                                 \
            (to)->Shear[k] = (from)->Shear[k];                                           \
    } while (0)

static inline void keep_gradients(struct hydro_input *in, const struct particle *p)
{
    COPY_GRADIENTS(in, p);
}

static inline void store_gradients(struct particle *p, const struct hydro_input *in)
{
    COPY_GRADIENTS(p, in);
}
#endif

/* Pack what the force loop reads of particle i, with its divisions done; the
 * gradients follow in complete_inputs (with individual steps, a sleeping particle's
 * are those it keeps). */
static void pack_hydro_input(struct hydro_input *in, const struct particle *p)
{
    for (int d = 0; d < DIM; d++) {
        in->Pos[d] = p->Pos[d];
        in->VelPred[d] = p->VelPred[d];
    }
    in->Hinv = 1.0 / p->Hsml;
    in->DwNorm = kernel_deriv_norm(p->Hsml);
    in->ForceNorm = p->DhsmlDensityFactor * in->DwNorm;
    in->Volume = 1.0 / p->Density;
    in->VolumeSpread = VOLUME_SPREAD * p->Hsml * p->Hsml;
    in->Density = p->Density;
    in->Pressure = p->Pressure;
    in->SoundSpeed = p->SoundSpeed;
    in->Mass = p->Mass;
#ifdef INDIVIDUAL_TIMESTEPS
    in->TimeBin = p->TimeBin;
    keep_gradients(in, p); /* a sleeping particle's, from its last density pass */
#endif
}

/* Gradients of rho, P and (the symmetric part of) v of particle i from the n
 * neighbours idx[] within h_i: (1/rho_i) sum_j m_j (q_j - q_i) grad_i W(r_ij, h_i).
 * i itself may be among them: it adds exact zeros. */
static void gradients_of(struct hydro_input *in, int i, const int *idx, int n)
{
    struct hydro_input *pi = &in[i];
    double grad_rho[DIM] = {0.0}, grad_p[DIM] = {0.0}, grad_v[DIM][DIM] = {{0.0}};
    for (int k = 0; k < n; k++) {
        const struct hydro_input *pj = &in[idx[k]];
        double dx[DIM], r2 = 0.0;
        for (int d = 0; d < DIM; d++) {
            dx[d] = nearest_image(pi->Pos[d] - pj->Pos[d]);
            r2 += dx[d] * dx[d];
        }
        double r = sqrt(r2);
        double fac = pj->Mass * kernel_shape_deriv(r * pi->Hinv) / MAX(r, DBL_MIN);
        double drho = fac * (pj->Density - pi->Density);
        double dp = fac * (pj->Pressure - pi->Pressure);
        for (int b = 0; b < DIM; b++) {
            grad_rho[b] += drho * dx[b];
            grad_p[b] += dp * dx[b];
            for (int a = 0; a < DIM; a++)
                grad_v[a][b] += fac * (pj->VelPred[a] - pi->VelPred[a]) * dx[b];
        }
    }
    double norm = pi->DwNorm / pi->Density;
    for (int d = 0; d < DIM; d++) {
        pi->GradDensity[d] = norm * grad_rho[d];
        pi->GradPressure[d] = norm * grad_p[d];
        pi->Shear[d] = norm * grad_v[d][d];
    }
#if DIM == 2
    pi->Shear[2] = 0.5 * norm * (grad_v[0][1] + grad_v[1][0]);
#elif DIM == 3
    pi->Shear[3] = 0.5 * norm * (grad_v[0][1] + grad_v[1][0]);
    pi->Shear[4] = 0.5 * norm * (grad_v[0][2] + grad_v[2][0]);
    pi->Shear[5] = 0.5 * norm * (grad_v[1][2] + grad_v[2][1]);
#endif
}

/* The gradients of the rows (every particle, or the active ones with individual
 * steps, sph.h) once all are packed: from the gather lists of the density pass, or,
 * where a list overflowed, from the tree.  Runs inside the force pass's parallel
 * region, w the thread's buffers; returns -1 when out of memory. */
static int complete_inputs(struct particle *P, struct hydro_input *in, const struct tree *t,
                           struct ngb_work *w)
{
    int nomem = 0;
#pragma omp for schedule(static)
    for (int k = 0; k < force_rows(t); k++) {
        int i = row_particle(t, k);
        if (t->gather_ok) {
            gradients_of(in, i, t->gather + t->gather_start[i], t->ngather[i]);
        } else if (ngb_gather(t, P[i].Pos, P[i].Hsml, REACH_GATHER, &w->single, &w->list)) {
            nomem = 1;
            continue;
        } else {
            gradients_of(in, i, w->list.idx, w->list.n);
        }
#ifdef INDIVIDUAL_TIMESTEPS
        store_gradients(&P[i], &in[i]);
#endif
    }
    return nomem ? -1 : 0;
}

static void start_sums(struct pair_sums *s, const struct hydro_input *pi)
{
    for (int l = 0; l < LANES; l++) {
        for (int d = 0; d < DIM; d++)
            s->acc[d][l] = 0.0;
        s->du[l] = 0.0;
        s->vsig_max[l] = 2.0 * pi->SoundSpeed;
    }
}

/* Particle i's rates from its lane sums: the acceleration, dA/dt from du/dt less the
 * adiabatic part P/rho^2 drho/dt = -f P/rho div v, and the signal velocity. */
static void finish_rates(struct particle *p, const struct pair_sums *s, const struct params *par)
{
    double gm1 = par->Gamma - 1.0;
    for (int d = 0; d < DIM; d++)
        p->Acc[d] = lane_sum(s->acc[d]);
    double adiabatic = -p->DhsmlDensityFactor * p->Pressure / p->Density * p->DivVel;
    p->DtEntropy = gm1 / pow(p->Density, gm1) * (lane_sum(s->du) - adiabatic);
    p->MaxSignalVel = lane_max(s->vsig_max);
}

#endif /* GSPH_H */
