# cython: language_level=3, boundscheck=False, wraparound=False
"""Thin wrapper over the C core in csrc/: declarations, buffer checks, nogil calls."""
from libc.stdlib cimport free, malloc

import numpy as np

cdef extern from "sph.h" nogil:
    struct particle:
        pass
    struct params:
        pass
    struct node:
        pass
    struct ngb_list:
        int n
        int *idx
    struct ngb_ranges:
        pass
    struct ngb_work:
        ngb_ranges single
        ngb_list list
    struct tree:
        ngb_work *work
    struct run_error:
        int code
        int particle
        char msg[2048]
    struct run_state:
        double Time
        double Dt
        double DtMin
        long long Step
        long long Updates
        tree tree
        run_error err

    int tree_alloc(tree *t, int npart)
    void tree_free(tree *t)
    int tree_build(tree *t, particle *P, int npart)
    cdef enum reach:
        REACH_GATHER
        REACH_SCATTER
    int ngb_gather(const tree *t, const double *pos, double radius, reach r,
                   ngb_ranges *ranges, ngb_list *lst)
    int run_init(run_state *s, particle *P, int npart, const params *par, double time,
                 int initial_entropy)
    int run_resume(run_state *s, particle *P, int npart, double time, long long step,
                   double dt, long long updates)
    int run_evolve(run_state *s, particle *P, int npart, const params *par,
                   double t_end, double max_seconds)
    void run_free(run_state *s)
    void run_time_bins(const run_state *s, int *nactive, int *min_bin, int *max_bin,
                       long long *woken)
    const char *build_options()
    int build_dimension()
    double build_boxsize()
    double build_boxmin()
    int build_timebin_max()
    int set_param(params *par, const char *name, double value)
    int particle_field_count()
    const char *particle_field_name(int k)
    size_t particle_field_offset(int k)
    int particle_field_length(int k)
    int particle_field_integer(int k)
    size_t particle_size()
    void set_default_threads()
    int get_max_threads()
    size_t format_rows(const double *data, int nrow, int ncol, char *buf)
    size_t format_rows_capacity(int nrow, int ncol)

cdef extern from "sph.h":
    enum: PARALLEL_MIN
    enum: ENTROPY_GIVEN, ENTROPY_FROM_U, ENTROPY_FROM_P

cdef extern from "kernel.h" nogil:
    void kernel_eval(double r, double h, double *wk, double *dwk)

cdef extern from "riemann.h" nogil:
    struct riemann_gas:
        pass
    riemann_gas make_riemann_gas "riemann_gas"(double gamma)
    void riemann_pair(double rho_l, double u_l, double p_l, double c_l, double rho_r,
                      double u_r, double p_r, double c_r, const riemann_gas *g,
                      double *p_star, double *u_star)

set_default_threads()

OPTIONS = build_options().decode()
ENTROPY_FROM = {"A": ENTROPY_GIVEN, "u": ENTROPY_FROM_U, "P": ENTROPY_FROM_P}
PARALLEL_MIN_PARTICLES = PARALLEL_MIN  # fewer particles than this: every loop serial
DIMENSION = build_dimension()
BOXSIZE = build_boxsize() or None
BOXMIN = build_boxmin()
TIMEBIN_MAX = build_timebin_max()  # a particle's time bin is 0 .. TIMEBIN_MAX


class RunError(RuntimeError):
    """The C core stopped a run: `code` says which check, `particle` which particle."""

    def __init__(self, code, particle, message):
        super().__init__(message)
        self.code = code
        self.particle = particle


def max_threads():
    return get_max_threads()


def particle_dtype():
    """The numpy dtype that mirrors struct particle, field by field, from the C side."""
    names, formats, offsets = [], [], []
    for k in range(particle_field_count()):
        name = particle_field_name(k).decode()
        length = particle_field_length(k)
        names.append(name)
        base = np.int64 if particle_field_integer(k) else np.float64
        vector = length > 1 or name in ("Pos", "Vel", "VelPred", "Acc")  # (1,) in 1-D too
        formats.append((base, (length,)) if vector else base)
        offsets.append(particle_field_offset(k))
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": particle_size()})


def format_table(double[:, ::1] data):
    """The rows of a table as snapshot text, "%.17g" values (see csrc/output.c)."""
    cdef int nrow = data.shape[0], ncol = data.shape[1]
    if nrow == 0 or ncol == 0:
        return b"\n" * nrow
    cdef size_t length, cap = format_rows_capacity(nrow, ncol)
    cdef char *buf = <char *> malloc(cap)
    if buf == NULL:
        raise MemoryError("snapshot text")
    try:
        with nogil:
            length = format_rows(&data[0, 0], nrow, ncol, buf)
        return buf[:length]
    finally:
        free(buf)


cdef particle *particle_pointer(object particles) except NULL:
    if particles.dtype != particle_dtype() or not particles.flags.c_contiguous:
        raise TypeError("particles must be a C-contiguous array of particle_dtype()")
    if len(particles) == 0:
        raise ValueError("no particles")
    cdef unsigned char[::1] raw = particles.view(np.uint8)
    return <particle *> &raw[0]


cdef void fill_params(params *par, dict values) except *:
    for key, value in values.items():
        if not set_param(par, key.encode(), float(value)):
            raise KeyError(f"this build ({OPTIONS}) has no parameter {key}")


def kernel(double[::1] r, double h):
    """W(r, h) and dW/dr(r, h) of the C kernel, for tests."""
    w = np.empty(r.shape[0])
    dw = np.empty(r.shape[0])
    cdef double[::1] wv = w, dwv = dw
    cdef Py_ssize_t k
    for k in range(r.shape[0]):
        kernel_eval(r[k], h, &wv[k], &dwv[k])
    return w, dw


def riemann(left, right, double gamma):
    """(p*, u*) of the build's C pair solver (csrc/riemann.h: the exact one, with
    -DGSPH_ANRS the adaptive non-iterative one) for states (rho, u, p), for tests."""
    cdef double rho_l = left[0], u_l = left[1], p_l = left[2]
    cdef double rho_r = right[0], u_r = right[1], p_r = right[2]
    cdef riemann_gas g = make_riemann_gas(gamma)
    cdef double p_star, u_star
    riemann_pair(rho_l, u_l, p_l, (gamma * p_l / rho_l) ** 0.5, rho_r, u_r, p_r,
                 (gamma * p_r / rho_r) ** 0.5, &g, &p_star, &u_star)
    return p_star, u_star


def neighbours(particles, double[:, ::1] queries, double[::1] radius, bint scatter):
    """IDs of the tree's neighbours of each query point (r < radius, and r < h_j when
    `scatter`), for tests; `particles` is reordered into tree order."""
    cdef particle *P = particle_pointer(particles)
    cdef int n = len(particles)
    cdef tree t
    cdef ngb_list *found
    cdef reach search = REACH_SCATTER if scatter else REACH_GATHER
    if tree_alloc(&t, n) or tree_build(&t, P, n):
        tree_free(&t)
        raise MemoryError("tree")
    ids = particles["ID"]
    out = []
    cdef Py_ssize_t q
    cdef int k
    try:
        for q in range(queries.shape[0]):
            if ngb_gather(&t, &queries[q, 0], radius[q], search, &t.work[0].single,
                          &t.work[0].list):
                raise MemoryError("neighbour list")
            found = &t.work[0].list
            out.append(np.sort(ids[[found.idx[k] for k in range(found.n)]]))
    finally:
        tree_free(&t)
    return out


cdef class Run:
    """A run of the C core on a particle array: `evolve(t_end)` advances it."""
    cdef run_state state
    cdef params par
    cdef object particles
    cdef particle *P
    cdef int npart
    cdef bint ready

    def __cinit__(self, particles, dict parameters, double time, str initial_entropy,
                  double dt_min, resume=None):
        """Start at `time` (forces computed here) with the Entropy field holding "u",
        "P" or "A" (see ENTROPY_FROM), or with resume=(step, dt, updates) continue a
        saved state whose accelerations and rates are already in `particles`."""
        self.ready = False
        self.P = particle_pointer(particles)
        self.particles = particles
        self.npart = len(particles)
        fill_params(&self.par, parameters)
        self.state.DtMin = dt_min
        cdef int status
        cdef int entropy_from = ENTROPY_FROM[initial_entropy]
        cdef long long step = resume[0] if resume else 0
        cdef double dt = resume[1] if resume else 0.0
        cdef long long updates = resume[2] if resume else 0
        with nogil:
            if resume is None:
                status = run_init(&self.state, self.P, self.npart, &self.par, time,
                                  entropy_from)
            else:
                status = run_resume(&self.state, self.P, self.npart, time, step, dt,
                                    updates)
        self.ready = True
        if status:
            self._raise()

    def __dealloc__(self):
        if self.ready:
            run_free(&self.state)

    def _raise(self):
        raise RunError(self.state.err.code, self.state.err.particle,
                       self.state.err.msg.decode())

    def evolve(self, double t_end, double max_seconds=1e300):
        """Advance to t_end, or return earlier once max_seconds of wall time passed."""
        cdef int status
        with nogil:
            status = run_evolve(&self.state, self.P, self.npart, &self.par, t_end,
                                max_seconds)
        if status:
            self._raise()
        return self.state.Time

    @property
    def time(self):
        return self.state.Time

    @property
    def step(self):
        return self.state.Step

    @property
    def dt(self):
        return self.state.Dt

    @property
    def updates(self):
        """Particle updates (density and force) since the start."""
        return self.state.Updates

    @property
    def time_bins(self):
        """(particles updated in the last step, lowest bin, highest bin, particles
        woken by the limiter so far) with individual time steps; None with the global
        step."""
        cdef int nactive, lo, hi
        cdef long long woken
        run_time_bins(&self.state, &nactive, &lo, &hi, &woken)
        return None if nactive < 0 else (nactive, lo, hi, woken)
