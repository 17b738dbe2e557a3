"""The run loop: parameters -> initial conditions (or a restart) -> C core -> snapshots.

Snapshot k is written at t = BegTime + k DtOutput exactly; between outputs the C core
runs many steps on its own and returns to Python only every second of wall time, to
let the progress line move and signals through.  Beside each snapshot goes a restart
file holding the particle state (accelerations and rates included), from which
`--restart` continues bit for bit.  Nothing finished is ever lost: files are written
whole (temporary file, then rename), Ctrl-C and SIGTERM stop between outputs with a
message, and a run that goes unphysical leaves a last `<base>_crash.txt`.
"""
import os
import re
import signal
import sys
import tempfile
import time as _time
import zipfile
from contextlib import contextmanager

import numpy as np

from . import core, ics
from .ics import ICError
from .params import ParamError, read_params
from .snapshot import ROWS_PER_WRITE, atomic_file, read_header, write_snapshot, write_table

COLUMNS = {1: ["x", "v"], 2: ["x", "y", "vx", "vy"], 3: ["x", "y", "z", "vx", "vy", "vz"]}
PHYSICS_KEYS = ("Gamma", "ArtBulkViscConst", "CourantFac", "Nngb", "MinAlpha",
                "ViscDecayLength", "ArtBulkCondConst")
# what a restart must match: the physics, the lattice and the output times
RESTART_KEYS = PHYSICS_KEYS + ("Ngrid", "RampWidth", "BegTime", "DtOutput")
RESTART_FIELDS = ("ID", "Pos", "Vel", "Mass", "Hsml", "Density", "Entropy", "Acc",
                  "DtEntropy", "DivVel", "Alpha", "DtAlpha",
                  # individual time steps: the bins, and what a sleeping particle's
                  # neighbours read of it before it is next active (GSPH: its gradients;
                  # IAD: its inverse moment matrix)
                  "TimeBin", "DhsmlDensityFactor", "CurlVel",
                  "GradDensity", "GradPressure", "Shear", "GradMatrix",
                  # CULLEN_DEHNEN: d(div v)/dt needs div v and the time of the last update
                  "VelGrad", "DivVelLast", "TimeLast")
SNAPSHOT_FIELDS = ("Pos", "Vel", "Density", "Entropy", "Hsml", "Alpha")
INDIVIDUAL_ONLY = ("TimeBin", "DhsmlDensityFactor", "CurlVel", "GradMatrix")
PROGRESS_AFTER = 3.0    # seconds of wall time before a live progress line appears
ENERGY_WARNING = 1e-3   # relative energy drift that earns a warning
# ... and the one that stops the run: every scheme here keeps the total energy to about
# 1e-3 (docs/stability.md, the stress matrix); a change by half of it is no discretisation error but
# an integration that has failed (GSPH at CourantFac 1.0 more than doubles it while
# every field stays finite and positive)
ENERGY_STOP = 0.5
NEIGHBOUR_WARNING = 4.0  # neighbour counts off Nngb by more than this factor: warning

# Parameter-file names and output bases that give away the scene they were made for.
SCENE_HINTS = (("shock", "ONE_D_SHOCKTUBE"), ("kh", "TWO_D_KH"), ("sedov", "THREE_D_SEDOV"))


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived; the run stops after its last complete output."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class RunStopped(RuntimeError):
    """The core stopped the run; `crash_file` holds the last state."""


def scene_hint(param_path, params):
    names = (os.path.basename(param_path).lower(), params["OutputFileBase"].lower())
    for prefix, scene in SCENE_HINTS:
        if any(os.path.basename(name).startswith(prefix) for name in names):
            return scene
    return None


def check_scene(param_path, params, scene):
    """Stop early when the parameter file was clearly written for another scene."""
    hint = scene_hint(param_path, params)
    if hint and hint != scene:
        raise ParamError(
            f"{param_path} is a {hint} parameter file, but this build is {scene}: in the "
            f"Makefile comment out 'OPT += -D{scene}', uncomment 'OPT += -D{hint}', run "
            "make, and run again")


def check_output_folder(base):
    """Fail before any work when the snapshots cannot be written."""
    folder = os.path.dirname(os.path.abspath(base))
    try:
        fd, probe = tempfile.mkstemp(prefix=".tmp_probe_", dir=folder)
    except OSError as err:
        raise OSError(f"cannot write the outputs {base}_<k>.txt into {folder}: "
                      f"{err.strerror}; make the folder writable or change "
                      "OutputFileBase") from None
    os.close(fd)
    os.unlink(probe)


def make_particles(sph, scene, params):
    """The structured particle array of the C core, filled with the scene's ICs, and
    what its Entropy field holds for now: "u" or "P" (the core makes it A)."""
    ic = ics.SCENES[scene](params)
    n = len(ic["mass"])
    particles = np.zeros(n, dtype=sph.particle_dtype())
    particles["Pos"] = ic["pos"]
    particles["Vel"] = ic["vel"]
    particles["Mass"] = ic["mass"]
    particles["Hsml"] = ic["h"]
    # u or P, converted to A with the SPH density of the lattice by the core
    given = "u" if "u" in ic else "P"
    particles["Entropy"] = ic[given]
    particles["ID"] = np.arange(n)
    set_initial_alpha(particles, params)
    return particles, given


def set_initial_alpha(particles, params):
    """The viscosity's alpha at the start, in builds where each particle has one."""
    if "DivVelLast" in particles.dtype.names:
        # Cullen & Dehnen's switch raises alpha within one step where a flow begins to
        # compress, so it starts at the floor: at full viscosity it would damp a shear
        # layer for its first few ViscDecayLength h / c
        particles["Alpha"] = params["MinAlpha"]
    elif "Alpha" in particles.dtype.names:
        # start at full viscosity: alpha decays within a few ViscDecayLength h / c where
        # it is not needed, while a cold medium that a shock is about to hit (c ~ 0, so
        # a long decay time) keeps it until the shock arrives
        particles["Alpha"] = params["ArtBulkViscConst"]


def id_order(particles):
    """The indices that put the particles in ID order, the order of every output."""
    return np.argsort(particles["ID"], kind="stable")


def row_blocks(n):
    """range(n) in slices of ROWS_PER_WRITE: the outputs hold the rows of one block at
    a time, never a copy of every particle."""
    return (slice(first, first + ROWS_PER_WRITE) for first in range(0, n, ROWS_PER_WRITE))


def snapshot_fields(particles, rows):
    """The fields a snapshot shows of particles[rows], each gathered on its own.  The
    rows come in ID order, scattered over the tree order in memory, and a gather of
    the whole particle struct (272 bytes in 3-D) read several times what the snapshot
    needs: at Sedov 32^3 the struct's gathers took 0.027 s a snapshot, these 0.005 s
    (the snapshot 0.071 s, now 0.039 s; 1 thread)."""
    return {f: particles[f][rows] for f in SNAPSHOT_FIELDS if f in particles.dtype.names}


def snapshot_columns(p, gamma, dim):
    """Column names and data of a snapshot of the particles whose fields p holds
    (snapshot_fields, in ID order).  Each row depends on its own particle alone, so
    blocks of rows give the bits of the whole table."""
    rho, entropy = p["Density"], p["Entropy"]
    pres = entropy * rho ** gamma
    u = pres / ((gamma - 1.0) * rho)
    names = COLUMNS[dim] + ["rho", "u", "P"]
    data = [p["Pos"][:, d] for d in range(dim)] + [p["Vel"][:, d] for d in range(dim)]
    data += [rho, u, pres]
    if dim == 3:
        r = np.sqrt(np.sum(p["Pos"] ** 2, axis=1))
        vr = np.sum(p["Pos"] * p["Vel"], axis=1) / np.where(r > 0, r, 1.0)
        names += ["r", "vr"]
        data += [r, vr]
    names += ["h", "A"]
    data += [p["Hsml"], entropy]
    if "Alpha" in p:
        names.append("alpha")
        data.append(p["Alpha"])
    return names, np.column_stack(data)


def restart_path(snapshot):
    root = snapshot[:-4] if snapshot.endswith(".txt") else snapshot
    return root + ".restart.npz"


def restart_fields(dtype):
    """The fields a restart keeps, of those this build's particles have."""
    individual = "TimeBin" in dtype.names
    return [f for f in RESTART_FIELDS if f in dtype.names
            and (individual or f not in INDIVIDUAL_ONLY)]


def write_restart(path, particles, order, k, sim, options):
    """The state of the particles after output k, in ID order (particles[order]), for
    --restart: the archive numpy.savez writes, each field copied into it a block of
    rows at a time (temporary file, then rename)."""
    meta = np.array([k, sim.step, sim.time, sim.dt, sim.updates])
    with atomic_file(path, "wb") as f, \
            zipfile.ZipFile(f, "w", zipfile.ZIP_STORED, allowZip64=True) as archive:
        for name, value in (("meta", meta), ("options", np.array(options))):
            with archive.open(name + ".npy", "w", force_zip64=True) as out:
                np.lib.format.write_array(out, value)
        for field in restart_fields(particles.dtype):
            column = particles[field]
            with archive.open(field + ".npy", "w", force_zip64=True) as out:
                np.lib.format.write_array_header_1_0(out, {
                    "descr": np.lib.format.dtype_to_descr(column.dtype),
                    "fortran_order": False, "shape": column.shape})
                for block in row_blocks(len(order)):
                    out.write(column[order[block]].tobytes())


def physics_options(options):
    """The options that change results: not the thread count nor SYSTYPE, since every
    thread count gives the same bits."""
    return sorted(w for w in options.split() if not w.startswith(("OMP=", "SYSTYPE=")))


def read_restart(snapshot, sph, params):
    """Particles and (k, step, time, dt) saved beside `snapshot`, checked against this
    build and parameter file."""
    path = restart_path(snapshot)
    if not os.path.exists(path):
        raise ParamError(f"cannot restart from {snapshot}: its restart file {path} is "
                         "missing (it is written beside every snapshot)")
    header = read_header(snapshot)
    with np.load(path) as saved:
        options = str(saved["options"])
        if physics_options(options) != physics_options(sph.OPTIONS):
            raise ParamError(f"{snapshot} was written by a build with '{options}', this "
                             f"build is '{sph.OPTIONS}': change the OPT lines back and "
                             "run make")
        for key in RESTART_KEYS:
            if key in params and header["params"].get(key) != str(params[key]):
                raise ParamError(f"cannot restart from {snapshot}: {key} was "
                                 f"{header['params'].get(key)} there and is {params[key]} "
                                 "in the parameter file; only MaxTime may change")
        particles = np.zeros(len(saved["ID"]), dtype=sph.particle_dtype())
        for field in restart_fields(particles.dtype):
            particles[field] = saved[field]
        meta = saved["meta"]
    check_time_bins(snapshot, path, particles, sph.TIMEBIN_MAX)
    k, step, time, dt = meta[:4]
    # files of earlier versions have no update count: with the global step it is N steps
    updates = meta[4] if len(meta) > 4 else len(particles) * step
    return particles, int(k), int(step), float(time), float(dt), int(updates)


def check_time_bins(snapshot, path, particles, most):
    """With individual steps every particle's time bin is 0 .. most: a restart file
    with another is damaged, and the core's bin counts and step lengths have no room
    for it."""
    if "TimeBin" not in particles.dtype.names:
        return
    bins = particles["TimeBin"]
    bad = np.flatnonzero((bins < 0) | (bins > most))
    if bad.size:
        raise ParamError(f"cannot restart from {snapshot}: its restart file {path} gives "
                         f"particle ID {particles['ID'][bad[0]]} the time bin "
                         f"{bins[bad[0]]}, outside 0..{most}: the file is damaged; restart "
                         "from another snapshot")


def conserved(particles, gamma):
    """Total mass, momentum (vector) and energy sum m (v^2/2 + u).  The energies are
    made a block of particles at a time into one array and then summed whole, which
    gives the bits of np.sum(m * (v^2/2 + u)) with smaller temporaries (numpy's
    pairwise sum depends on the array summed, not on how it was filled).  The core's
    health check has made every particle's energy finite, but a sum over many
    particles of a run that is blowing up can still overflow: that stops the run in
    sph's words."""
    m, v = particles["Mass"], particles["Vel"]
    energies = np.empty(len(particles))
    with np.errstate(over="ignore", invalid="ignore"):
        momentum = np.sum(m[:, None] * v, axis=0)
        for block in row_blocks(len(particles)):
            mb, vb = m[block], v[block]
            u = particles["Entropy"][block] * particles["Density"][block] ** (gamma - 1.0) \
                / (gamma - 1.0)
            energies[block] = mb * (0.5 * np.sum(vb * vb, axis=1) + u)
        energy = np.sum(energies)
    if not (np.isfinite(energy) and np.all(np.isfinite(momentum))):
        raise RuntimeError("the total energy or momentum overflows: the run has blown up. "
                           "Likely fix: lower CourantFac (or, in a build with a viscosity, "
                           "raise ArtBulkViscConst)")
    return np.sum(m), momentum, energy


class ConservationLog:
    """<base>_conservation.txt: one row per output, rewritten whole each time."""

    def __init__(self, base, dim, resume_time=None):
        self.path = base + "_conservation.txt"
        self.rows = []
        axes = "xyz"[:dim]
        self.header = ("sph conservation log\ncolumns time step mass "
                       + " ".join("p" + a for a in axes) + " energy rel_energy_change")
        if resume_time is not None and os.path.exists(self.path):
            rows = np.loadtxt(self.path, ndmin=2)
            self.rows = [list(r) for r in rows if r[0] <= resume_time]

    def add(self, time, step, mass, momentum, energy):
        e0 = self.rows[0][-2] if self.rows else energy
        self.rows.append([time, step, mass, *momentum, energy, energy / e0 - 1.0])
        write_table(self.path, np.array(self.rows), self.header, fmt="%.17g")
        return self.rows[-1][-1]


class Signals:
    """SIGINT and SIGTERM raise Interrupted, but never in the middle of writing."""

    def __init__(self):
        self.pending = None
        self.writing = False

    def handle(self, signum, frame):
        self.pending = signum
        if not self.writing:
            raise Interrupted(signum)

    @contextmanager
    def installed(self):
        old = {s: signal.signal(s, self.handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    @contextmanager
    def deferred(self):
        self.writing = True
        try:
            yield
        finally:
            self.writing = False
        if self.pending is not None:
            raise Interrupted(self.pending)


def output_times(params):
    beg, dt_out = params["BegTime"], params["DtOutput"]
    n_out = int(np.floor((params["MaxTime"] - beg) / dt_out * (1.0 + 1e-12)))
    return [beg + k * dt_out for k in range(n_out + 1)]


class Warnings:
    """Warnings a run earns once each: energy drift, neighbour counts far from Nngb."""

    def __init__(self, params, stream):
        self.nngb, self.stream, self.said = params["Nngb"], stream, set()

    def say(self, key, text):
        if key not in self.said:
            self.said.add(key)
            print(f"sph: warning: {text}", file=self.stream)

    def check(self, particles, drift, time):
        if abs(drift) > ENERGY_WARNING:
            self.say("energy", f"total energy has drifted by {drift:+.2e} (more than "
                               f"{ENERGY_WARNING:g}) by t = {time:g}: lower CourantFac "
                               "for better conservation")
        ngb = particles["NumNgb"]
        low, high = self.nngb / NEIGHBOUR_WARNING, self.nngb * NEIGHBOUR_WARNING
        if ngb.min() < low or ngb.max() > high:
            self.say("ngb", f"at t = {time:g} neighbour counts range over "
                            f"{ngb.min():g}..{ngb.max():g} for Nngb = {self.nngb:g}: the "
                            "particle distribution is far from uniform (check the ICs)")


def check_energy(drift, time):
    """Stop a run whose total energy has changed by more than ENERGY_STOP."""
    if abs(drift) > ENERGY_STOP:
        raise RuntimeError(f"the total energy has changed by {drift:+.2e} by t = {time:g} "
                           f"(more than {ENERGY_STOP:g} of it): the time integration has "
                           "failed; lower CourantFac")


def run(param_path, restart=None, stream=sys.stdout):
    """Run the parameter file with the compiled core (or continue from the snapshot
    `restart`); returns the last snapshot's path."""
    sph = core.load()
    scene = core.scene_of(sph.OPTIONS)
    params = read_params(param_path, core.option_set(sph.OPTIONS))
    check_scene(param_path, params, scene)
    gamma, dim, base = params["Gamma"], sph.DIMENSION, params["OutputFileBase"]
    physics = {k: params[k] for k in PHYSICS_KEYS if k in params}
    if "INDIVIDUAL_TIMESTEPS" in core.option_set(sph.OPTIONS):
        physics["DtOutput"] = params["DtOutput"]  # the step of time bin 0
    times = output_times(params)
    dt_min = 1e-10 * (params["MaxTime"] - params["BegTime"])
    check_output_folder(base)

    print(f"sph: build {sph.OPTIONS}, {sph.max_threads()} thread(s)", file=stream)
    if restart:
        particles, k0, step, t0, dt, updates = read_restart(restart, sph, params)
        first, start_time = k0 + 1, t0
    else:
        try:
            particles, given = make_particles(sph, scene, params)
        except ICError as err:
            raise ParamError(f"{param_path}: initial conditions: {err}") from None
        first, start_time = 0, params["BegTime"]
    print(f"sph: {len(particles)} particles, outputs {base}_{first}.txt .. "
          f"{base}_{len(times) - 1}.txt", file=stream)
    warnings = Warnings(params, stream)
    start = _time.perf_counter()
    done, sim = None, None
    try:
        with Signals().installed() as signals:
            if restart:
                sim = sph.Run(particles, physics, t0, "A", dt_min,
                              resume=(step, dt, updates))
                print(f"sph: restart from {restart} (t = {t0:g}, step {step})", file=stream)
            else:
                sim = sph.Run(particles, physics, start_time, given, dt_min)
            log = ConservationLog(base, dim, resume_time=t0 if restart else None)
            for k in range(first, len(times)):
                advance(sim, times[k], start, len(particles))
                with signals.deferred():
                    path = write_output(particles, k, times[k], sim, sph, params, dim)
                    drift = log.add(times[k], sim.step, *conserved(particles, gamma))
                    done = path
                report(stream, times[k], sim, start, drift, path, len(particles))
                check_energy(drift, times[k])
                warnings.check(particles, drift, times[k])
    except Interrupted as sig:
        last = f"the last complete snapshot is {done}" if done else "no snapshot was written"
        hint = f"; continue with --restart {done}" if done else ""
        where = f" at t = {sim.time:.6g}, step {sim.step}" if sim else ""
        print(f"\nsph: stopped by {sig}{where}: {last}{hint}", file=sys.stderr)
        raise
    except RuntimeError as err:  # the core's RunError, or a check here (overflow, energy)
        crash = write_crash(particles, base, sim, start_time, sph, params, dim, err)
        raise RunStopped(f"{err}\nsph: the state at the stop is in {crash}.") from None
    return done


def time_bins(sim, npart):
    """With individual time steps, the share of particles the last step updated, the
    spread of the bins, the updates and the wake-ups so far, for the progress lines;
    "" with the global step."""
    bins = sim.time_bins
    if bins is None:
        return ""
    nactive, lo, hi, woken = bins
    return (f"active {100.0 * nactive / npart:5.1f}% bins {lo}-{hi} "
            f"updates {sim.updates} woken {woken}  ")


def advance(sim, t_out, start, npart):
    while sim.time < t_out:
        sim.evolve(t_out, max_seconds=1.0)
        elapsed = _time.perf_counter() - start
        if elapsed > PROGRESS_AFTER and sim.time < t_out and sys.stderr.isatty():
            print(f"\r  t = {sim.time:.6g}  step {sim.step}  dt {sim.dt:.3g}  "
                  f"{time_bins(sim, npart)}wall {elapsed:.1f} s", end="", file=sys.stderr,
                  flush=True)


def write_output(particles, k, t_out, sim, sph, params, dim):
    """Snapshot k and its restart file; `sph` is the compiled core."""
    path = f"{params['OutputFileBase']}_{k}.txt"
    order = id_order(particles)  # once, for both files
    write_particles(path, particles, order, t_out, sim.step, sph, params, dim)
    write_restart(restart_path(path), particles, order, k, sim, sph.OPTIONS)
    return path


def write_particles(path, particles, order, time, step, sph, params, dim, extra_header=(),
                    crash=False):
    """The snapshot of particles[order], its columns made a block of rows at a time.
    A value that overflows (P = A rho^gamma of a state the health check passed) stops
    the run, and the snapshot is not written; a crash file is written whatever it
    holds."""
    gamma = params["Gamma"]
    names = snapshot_columns(snapshot_fields(particles, order[:0]), gamma, dim)[0]

    def blocks():
        for block in row_blocks(len(order)):
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                data = snapshot_columns(snapshot_fields(particles, order[block]), gamma,
                                        dim)[1]
            if not crash and not np.all(np.isfinite(data)):
                raise RuntimeError(f"snapshot {path} would hold values that overflow (P = "
                                   "A rho^gamma or v_r): check Gamma and the states in the "
                                   "parameter file")
            yield data

    write_snapshot(path, names, blocks(), time, step, sph.OPTIONS, params,
                   extra_header=extra_header, format_table=sph.format_table)


def write_crash(particles, base, sim, start_time, sph, params, dim, err):
    """The state at a stop (at the start, if the core stopped before its first step)."""
    path = f"{base}_crash.txt"
    reason = re.sub(r"\s+", " ", str(err))
    time, step = (sim.time, sim.step) if sim else (start_time, 0)
    with np.errstate(all="ignore"):  # the state may hold the NaN that stopped it
        write_particles(path, particles, id_order(particles), time, step, sph, params, dim,
                        extra_header=[f"crash {reason}"], crash=True)
    return path


def report(stream, t_out, sim, start, drift, path, npart):
    if sys.stderr.isatty() and _time.perf_counter() - start > PROGRESS_AFTER:
        print("\r", end="", file=sys.stderr)
    print(f"t = {t_out:<10.6g} step {sim.step:<7d} dt {sim.dt:<10.3e} "
          f"{time_bins(sim, npart)}"
          f"wall {_time.perf_counter() - start:8.2f} s  E/E0-1 = {drift:+.2e}  -> {path}",
          file=stream, flush=True)
