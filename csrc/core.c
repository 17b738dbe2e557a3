/* core.c -- what Python needs to know about this build: the options it was compiled
 * with, the particle struct's layout, the parameters it takes, the thread count. */
#include <stdlib.h>
#include <string.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "sph.h"

#define STR2(x) #x
#define STR(x) STR2(x)

const char *build_options(void)
{
    return SCENE_NAME
#if defined(PERIODIC)
        " PERIODIC=" STR(PERIODIC)
#endif
#ifdef REDUCEVISC
        " REDUCEVISC"
#endif
#ifdef CULLEN_DEHNEN
        " CULLEN_DEHNEN"
#endif
#ifdef AC
        " AC"
#endif
#ifdef GSPH
        " GSPH"
#endif
#ifdef GSPH_ANRS
        " GSPH_ANRS"
#endif
#ifdef WENDLAND_C4
        " WENDLAND_C4"
#endif
#ifdef WENDLAND_C6
        " WENDLAND_C6"
#endif
#ifdef IAD
        " IAD"
#endif
#ifdef INDIVIDUAL_TIMESTEPS
        " INDIVIDUAL_TIMESTEPS"
#endif
#ifdef REFRESH_SLEEPERS
        " REFRESH_SLEEPERS"
#endif
#ifdef _OPENMP
        " SYSTYPE=with_omp OMP=" STR(OMP)
#else
        " SYSTYPE=without_omp"
#endif
        ;
}

int build_dimension(void) { return DIM; }

double build_boxsize(void)
{
#ifdef PERIODIC
    return BOXSIZE;
#else
    return 0.0;
#endif
}

double build_boxmin(void)
{
#ifdef PERIODIC
    return BOXMIN;
#else
    return 0.0;
#endif
}

/* The number of the shortest time bin (bin 0 steps DtOutput); -1 without individual
 * steps. */
int build_timebin_max(void)
{
#ifdef INDIVIDUAL_TIMESTEPS
    return TIMEBIN_MAX;
#else
    return -1;
#endif
}

/* Set a parameter by its parameter-file key; 0 if this build has no such parameter. */
int set_param(struct params *par, const char *name, double value)
{
#define PARAM(key)                                                                       \
    if (strcmp(name, #key) == 0) {                                                       \
        par->key = value;                                                                \
        return 1;                                                                        \
    }
    PARAM(Gamma)
#ifndef GSPH
    PARAM(ArtBulkViscConst)
#endif
    PARAM(CourantFac)
    PARAM(Nngb)
#ifdef VARIABLE_ALPHA
    PARAM(MinAlpha)
    PARAM(ViscDecayLength)
#endif
#ifdef AC
    PARAM(ArtBulkCondConst)
#endif
#ifdef INDIVIDUAL_TIMESTEPS
    PARAM(DtOutput)
#endif
#undef PARAM
    return 0;
}

/* The particle struct's fields, so that numpy can mirror it exactly. */
struct field {
    const char *name;
    size_t offset;
    int length;  /* 8-byte values */
    int integer; /* long long, not double */
};

#define FIELD(name, n) {#name, offsetof(struct particle, name), n, 0}
#define INTEGER_FIELD(name) {#name, offsetof(struct particle, name), 1, 1}
static const struct field fields[] = {
    FIELD(Pos, DIM),        FIELD(Vel, DIM),        FIELD(VelPred, DIM),
    FIELD(Acc, DIM),        FIELD(Mass, 1),         FIELD(Hsml, 1),
    FIELD(Density, 1),      FIELD(DhsmlDensityFactor, 1), FIELD(Entropy, 1),
    FIELD(EntropyPred, 1),  FIELD(DtEntropy, 1),    FIELD(Pressure, 1),
    FIELD(SoundSpeed, 1),   FIELD(DivVel, 1),       FIELD(CurlVel, 1),
    FIELD(Balsara, 1),      FIELD(MaxSignalVel, 1), FIELD(NumNgb, 1),
#ifdef REDUCEVISC
    FIELD(Alpha, 1),        FIELD(AlphaPred, 1),    FIELD(DtAlpha, 1),
#endif
#ifdef CULLEN_DEHNEN
    FIELD(Alpha, 1),        FIELD(DivVelLast, 1),   FIELD(TimeLast, 1),
#endif
#ifdef LINEAR_GRADIENTS
    FIELD(GradMatrix, NSHEAR), FIELD(VelGrad, DIM * DIM),
#endif
#ifdef INDIVIDUAL_TIMESTEPS
    INTEGER_FIELD(TimeBin), INTEGER_FIELD(TiBegin),
#ifdef GSPH
    FIELD(GradDensity, DIM), FIELD(GradPressure, DIM), FIELD(Shear, NSHEAR),
#endif
#endif
    INTEGER_FIELD(ID),
};
#undef FIELD
#undef INTEGER_FIELD

int particle_field_count(void) { return (int)(sizeof(fields) / sizeof(fields[0])); }
const char *particle_field_name(int k) { return fields[k].name; }
size_t particle_field_offset(int k) { return fields[k].offset; }
int particle_field_length(int k) { return fields[k].length; }
int particle_field_integer(int k) { return fields[k].integer; }
size_t particle_size(void) { return sizeof(struct particle); }

/* -DOMP=N is the default thread count; OMP_NUM_THREADS overrides it at run time. */
void set_default_threads(void)
{
#ifdef _OPENMP
    if (!getenv("OMP_NUM_THREADS"))
        omp_set_num_threads(OMP);
#endif
}

int get_max_threads(void)
{
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}
