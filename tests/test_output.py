"""Snapshot text from the C formatter (csrc/output.c) is byte for byte what
numpy.savetxt(fmt="%.17g") writes, whatever the thread count, and reads back exactly;
the snapshots, restart files and sums that sph.run makes a block of rows at a time are
bit for bit those of the whole arrays at once."""
import io
import os
import subprocess
import sys
import types

import numpy as np
import pytest

from conftest import PLAIN
from conftest import SEDOV_PLAIN as OPT
from sph.run import (conserved, id_order, restart_fields, snapshot_columns,
                     write_particles, write_restart)
from sph.snapshot import ROWS_PER_WRITE, read_snapshot, write_snapshot


def awkward_table(nrow, ncol, seed=3):
    """Doubles over the whole exponent range, with the values a formatter gets wrong
    first: NaN of both signs, infinities, -0, subnormals, exact powers of ten."""
    rng = np.random.default_rng(seed)
    table = rng.standard_normal((nrow, ncol)) * 10.0 ** rng.integers(-310, 308, (nrow, ncol))
    specials = [np.nan, -np.nan, np.inf, -np.inf, -0.0, 0.0, 5e-324, 2.2250738585072014e-308,
                1e16, 1e-5, 0.1, 1.0 / 3.0, -1.7976931348623157e308]
    table[0, :] = np.resize(specials, ncol)
    return table


def savetxt_bytes(table):
    out = io.BytesIO()
    np.savetxt(out, table, fmt="%.17g")
    return out.getvalue()


def test_format_table_matches_savetxt(build):
    module = build(OPT).module()
    # more rows than PARALLEL_MIN, so the threads split the rows
    table = awkward_table(module.PARALLEL_MIN_PARTICLES + 1234, 13)
    assert module.format_table(table) == savetxt_bytes(table)
    assert module.format_table(table[:1]) == savetxt_bytes(table[:1])
    assert module.format_table(np.empty((0, 13))) == b""


def hard_roundings(count, seed=5):
    """Doubles of the formatter's own exact range (csrc/output.c: 1e-44 < |x| < 2^52)
    where a 17-digit rounding goes wrong first: the nearest doubles to decimal ties
    (18 digits ending in 5) and their neighbours, powers of ten and the doubles just
    around them, exact halves and powers of two."""
    rng = np.random.default_rng(seed)
    digits = rng.integers(10**17, 10**18, count) // 10 * 10 + 5
    ties = np.array([float(f"{d}e{e}") for d, e in zip(digits, rng.integers(-62, 0, count))])
    tens = 10.0 ** np.arange(-47, 18)
    steps = np.arange(1, 40)[:, None] * np.spacing(tens)
    return np.concatenate([ties, np.nextafter(ties, np.inf), np.nextafter(ties, -np.inf),
                           -ties, tens, (tens + steps).ravel(), (tens - steps / 2).ravel(),
                           np.arange(64) * 0.5, 2.0 ** -np.arange(200),
                           2.0 ** np.arange(60) - 1])


def test_format_rounds_as_printf_where_it_does_not_call_it(build):
    module = build(OPT).module()
    values = hard_roundings(6000)
    table = values[: values.size // 4 * 4].reshape(-1, 4)
    assert module.format_table(table) == savetxt_bytes(table)


def test_format_table_same_for_one_and_two_threads(build, tmp_path):
    table = awkward_table(20000, 7)
    np.save(tmp_path / "table.npy", table)
    script = ("import sys, numpy as np; from sph import _sph; "
              "sys.stdout.buffer.write(_sph.format_table(np.load('table.npy')))")
    texts = []
    for threads in ("1", "2"):
        env = build(OPT).env(OMP_NUM_THREADS=threads)
        result = subprocess.run([sys.executable, "-c", script], env=env,
                                capture_output=True, check=True, cwd=tmp_path)
        texts.append(result.stdout)
    assert texts[0] == texts[1] == savetxt_bytes(table)


def test_snapshot_written_in_c_is_the_numpy_one(build, tmp_path):
    module = build(OPT).module()
    table = awkward_table(5000, 4)
    args = (["x", "v", "rho", "P"], table, 0.25, 17, "THREE_D_SEDOV", {"Ngrid": "8"})
    write_snapshot(tmp_path / "c.txt", *args, format_table=module.format_table)
    write_snapshot(tmp_path / "numpy.txt", *args)
    assert (tmp_path / "c.txt").read_bytes() == (tmp_path / "numpy.txt").read_bytes()
    header, columns = read_snapshot(tmp_path / "c.txt")
    assert header["step"] == "17"
    np.testing.assert_array_equal(columns["rho"], table[:, 2])  # %.17g round-trips


# ------------------------------------- outputs written a block of rows at a time (sph.run)

GAMMA = 1.666666666666667


def random_particles(module, n, seed=5):
    """Particles in no particular order (IDs shuffled, as in tree order) with fields
    over several decades, so that any change in rounding shows."""
    rng = np.random.default_rng(seed)
    particles = np.zeros(n, dtype=module.particle_dtype())
    for name in particles.dtype.names:
        shape = particles[name].shape
        particles[name] = rng.uniform(0.5, 1.5, shape) * 10.0 ** rng.integers(-6, 6, shape)
    particles["Vel"] *= rng.choice([-1.0, 1.0], particles["Vel"].shape)
    particles["ID"] = rng.permutation(n)
    return particles


def test_snapshot_in_blocks_is_the_whole_table(build, tmp_path):
    """run.write_particles gathers the fields it shows and makes and formats the columns
    a block of ROWS_PER_WRITE rows at a time; the file must be byte for byte the one of
    the whole table at once, made from the whole particle struct in ID order."""
    module = build(OPT).module()
    particles = random_particles(module, 2 * ROWS_PER_WRITE + 123)
    order = id_order(particles)
    params = {"Gamma": GAMMA, "Ngrid": 8}
    write_particles(str(tmp_path / "blocks.txt"), particles, order, 0.5, 7, module, params, 3)
    whole = particles[order]  # the whole struct gathered: not snapshot_fields' own way
    names, data = snapshot_columns({f: whole[f] for f in whole.dtype.names}, GAMMA, 3)
    write_snapshot(tmp_path / "whole.txt", names, data, 0.5, 7, module.OPTIONS, params,
                   format_table=module.format_table)
    assert (tmp_path / "blocks.txt").read_bytes() == (tmp_path / "whole.txt").read_bytes()


def test_restart_archive_is_the_savez_one(build, tmp_path):
    """run.write_restart copies each field into the archive a block of rows at a time;
    every member must hold the bytes numpy.savez writes for particles[order]."""
    module = build(OPT).module()
    particles = random_particles(module, 2 * ROWS_PER_WRITE + 45)
    order = id_order(particles)
    sim = types.SimpleNamespace(step=12, time=0.25, dt=1e-3, updates=5000)
    write_restart(str(tmp_path / "blocks.npz"), particles, order, 3, sim, module.OPTIONS)
    p = particles[order]
    np.savez(tmp_path / "whole.npz", meta=np.array([3, sim.step, sim.time, sim.dt, sim.updates]),
             options=np.array(module.OPTIONS), **{f: p[f] for f in restart_fields(p.dtype)})
    with np.load(tmp_path / "blocks.npz") as blocks, np.load(tmp_path / "whole.npz") as whole:
        assert sorted(blocks.files) == sorted(whole.files)
        for name in whole.files:
            member = name + ".npy"
            assert blocks.zip.read(member) == whole.zip.read(member), name


@pytest.mark.parametrize("opt", [PLAIN, OPT], ids=["1d", "3d"])
def test_conserved_has_the_bits_of_the_whole_array_sums(build, opt):
    """run.conserved makes the energies a block of particles at a time; mass, momentum
    and energy must be bit for bit those of the whole-array expressions (the
    conservation log is written with every digit)."""
    module = build(opt).module()
    particles = random_particles(module, 3 * ROWS_PER_WRITE + 17)
    m, v = particles["Mass"], particles["Vel"]
    u = particles["Entropy"] * particles["Density"] ** (GAMMA - 1.0) / (GAMMA - 1.0)
    expected = (np.sum(m), np.sum(m[:, None] * v, axis=0),
                np.sum(m * (0.5 * np.sum(v * v, axis=1) + u)))
    mass, momentum, energy = conserved(particles, GAMMA)
    assert np.float64(mass).tobytes() == expected[0].tobytes()
    assert momentum.tobytes() == expected[1].tobytes()
    assert np.float64(energy).tobytes() == expected[2].tobytes()
