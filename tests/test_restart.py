"""Issue 7, continued: SIGINT / SIGTERM stop a run between outputs without losing a
file, and `--restart SNAPSHOT` continues bit for bit (1-D, 2-D KH, REDUCEVISC + AC,
GSPH, CULLEN_DEHNEN, IAD),
refusing a changed physics parameter or a build with other options.
"""
import glob
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import (KH_PLAIN, ONE_D_AC, PLAIN, SHOCK_AC, SHOCKTUBE,
                      assert_one_error_line, output_number, scene_params, write_param)
from sph.snapshot import read_snapshot


KH = scene_params("kh/kh.param", Ngrid=32, MaxTime=0.3)
# ~5-10 s on 2 cores: 21 outputs of 2000 particles
LONG_TUBE = dict(SHOCKTUBE, Ngrid=3200, DtOutput=0.005)


def sph_cmd(param, *args):
    return [sys.executable, "-m", "sph", param, *args]


def run(build_, folder, param, *args, timeout=300):
    return subprocess.run(sph_cmd(param, *args), cwd=str(folder), env=build_.env(),
                          capture_output=True, text=True, timeout=timeout)


def prepare(folder, values, name=None):
    os.makedirs(str(folder), exist_ok=True)
    name = name or f"{values['OutputFileBase']}.param"
    write_param(str(folder), name, **values)
    return name


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


def snapshot_path(folder, base, k):
    return os.path.join(str(folder), f"{base}_{k}.txt")


# ------------------------------------------------------------------------ signals

@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_stops_between_outputs(build, tmp_path, signum):
    """Send the signal as soon as the 3rd snapshot exists: exit 128 + signum, a message
    that names the last complete snapshot and how to continue, every snapshot present
    whole (right number of rows, its restart file beside it), no temporary file left;
    and the hint works: --restart from the named snapshot continues."""
    b = build(PLAIN)
    param = prepare(tmp_path, LONG_TUBE)
    proc = subprocess.Popen(sph_cmd(param), cwd=str(tmp_path), env=b.env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    third = snapshot_path(tmp_path, "shocktube", 2)
    deadline = time.monotonic() + 120
    while not os.path.exists(third) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before the signal could be sent"
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, (proc.returncode, err)
    assert "Traceback" not in err, err

    present = sorted(int(os.path.basename(p)[len("shocktube_"):-4])
                     for p in glob.glob(os.path.join(str(tmp_path), "shocktube_*.txt"))
                     if os.path.basename(p)[len("shocktube_"):-4].isdigit())
    assert present == list(range(len(present))) and len(present) >= 3
    assert present[-1] < 20, "the signal did not stop the run"
    nrows = {len(np.loadtxt(snapshot_path(tmp_path, "shocktube", k), ndmin=2))
             for k in present}
    assert nrows == {2000}
    for k in present:
        assert os.path.exists(os.path.join(str(tmp_path), f"shocktube_{k}.restart.npz"))
    assert not glob.glob(os.path.join(str(tmp_path), ".tmp_*"))

    last = f"shocktube_{present[-1]}.txt"
    name = signal.Signals(signum).name
    assert f"stopped by {name}" in err, err
    assert f"the last complete snapshot is {last}" in err, \
        f"{last} is the last complete snapshot on disk, but stderr says: {err!r}"
    assert f"--restart {last}" in err, err

    # the hint works (MaxTime may change on a restart: stop two outputs later)
    values = dict(LONG_TUBE, MaxTime=LONG_TUBE["DtOutput"] * (present[-1] + 2))
    write_param(str(tmp_path), param, **values)
    again = run(b, tmp_path, param, "--restart", last)
    assert again.returncode == 0, again.stderr
    assert os.path.exists(snapshot_path(tmp_path, "shocktube", present[-1] + 2))


# ------------------------------------------------------------------------ restarts

def assert_restart_identical(build_, root, values, restart_k, last_k):
    """Run `values` uninterrupted in root/full; run it again in root/cut, delete the
    outputs after restart_k, restart from restart_k: the outputs restart_k+1..last_k
    must be byte-identical, and so must the conservation log."""
    base = values["OutputFileBase"]
    full, cut = root / "full", root / "cut"
    for folder in (full, cut):
        param = prepare(folder, values)
        result = run(build_, folder, param)
        assert result.returncode == 0, result.stderr
    for k in range(restart_k + 1, last_k + 1):
        os.unlink(snapshot_path(cut, base, k))
        os.unlink(os.path.join(str(cut), f"{base}_{k}.restart.npz"))
    result = run(build_, cut, f"{base}.param", "--restart", f"{base}_{restart_k}.txt")
    assert result.returncode == 0, result.stderr
    assert f"restart from {base}_{restart_k}.txt" in result.stdout
    for k in range(last_k + 1):
        assert read_bytes(snapshot_path(full, base, k)) == \
            read_bytes(snapshot_path(cut, base, k)), f"{base}_{k}.txt differs after restart"
    assert not os.path.exists(snapshot_path(cut, base, last_k + 1))
    return full, cut


def test_restart_shocktube_bit_for_bit(build, tmp_path):
    full, cut = assert_restart_identical(build(PLAIN), tmp_path, SHOCKTUBE, 5, 10)
    log = "shocktube_conservation.txt"
    assert read_bytes(os.path.join(str(full), log)) == read_bytes(os.path.join(str(cut), log))


def test_restart_kh_bit_for_bit(build, tmp_path):
    assert_restart_identical(build(KH_PLAIN), tmp_path, KH, 1, 3)


def test_restart_reducevisc_ac_bit_for_bit(build, tmp_path):
    full, _ = assert_restart_identical(build(ONE_D_AC), tmp_path, SHOCK_AC, 5, 10)
    header, cols = read_snapshot(snapshot_path(full, "shock_ac", 10))
    assert "alpha" in cols
    # alpha has moved off its start somewhere: the restart carried a live field
    assert np.ptp(cols["alpha"]) > 0


def test_restart_cullen_dehnen_bit_for_bit(build, tmp_path):
    """Cullen & Dehnen's alpha needs div v and the time of the particle's last update
    (d(div v)/dt, csrc/hydro.c): both come with the restart state."""
    values = scene_params("shocktube/shock_cd.param", "CULLEN_DEHNEN")
    full, cut = assert_restart_identical(build("-DONE_D_SHOCKTUBE -DCULLEN_DEHNEN -DOMP=2"),
                                         tmp_path, values, 5, 10)
    log = "shock_cd_conservation.txt"
    assert read_bytes(os.path.join(str(full), log)) == read_bytes(os.path.join(str(cut), log))
    assert np.ptp(read_snapshot(snapshot_path(full, "shock_cd", 10))[1]["alpha"]) > 0


def test_restart_gsph_bit_for_bit(build, tmp_path):
    """GSPH keeps the entropy as its thermal field and its forces depend on the state
    alone (gsph.h), so a restart continues it bit for bit too."""
    values = scene_params("shocktube/shock_gsph.param", "GSPH")
    full, cut = assert_restart_identical(build("-DONE_D_SHOCKTUBE -DGSPH -DOMP=2"),
                                         tmp_path, values, 5, 10)
    log = "shock_gsph_conservation.txt"
    assert read_bytes(os.path.join(str(full), log)) == read_bytes(os.path.join(str(cut), log))


def test_restart_kh_gsph_bit_for_bit(build, tmp_path):
    values = scene_params("kh/kh_gsph.param", "GSPH", Ngrid=32, MaxTime=0.3)
    assert_restart_identical(build("-DTWO_D_KH -DGSPH -DOMP=2"), tmp_path, values, 1, 3)


KH_BEST = scene_params("kh/kh_mcnally_best.param", "TWO_D_KH CULLEN_DEHNEN WENDLAND_C6 IAD",
                       Ngrid=32, MaxTime=0.3, DtOutput=0.1)


def test_restart_kh_best_bit_for_bit(build, tmp_path):
    """The best KH set, CULLEN_DEHNEN + WENDLAND_C6 + IAD: with the global step the
    density pass gives every particle its moment matrix before the force, so the
    restart state needs none; the switch's alpha, last div v and its time come with it."""
    opt = "-DTWO_D_KH -DCULLEN_DEHNEN -DWENDLAND_C6 -DIAD -DOMP=2"
    assert_restart_identical(build(opt), tmp_path, KH_BEST, 1, 3)


def test_restart_kh_gsph_wendland_bit_for_bit(build, tmp_path):
    values = scene_params("kh/kh_gsph_wendland.param", "GSPH WENDLAND_C4", Ngrid=32,
                          MaxTime=0.3)
    assert_restart_identical(build("-DTWO_D_KH -DGSPH -DWENDLAND_C4 -DOMP=2"), tmp_path,
                             values, 1, 3)


# Individual time steps: the bins come with the restart state (every output is a tick
# where all steps end), and so do the fields a sleeping particle's neighbours read.
INDIVIDUAL_CASES = {
    # the tube chooses the global step in every interval; "-steps" never does (conftest)
    "1d": ("-DONE_D_SHOCKTUBE -DINDIVIDUAL_TIMESTEPS -DOMP=2", SHOCKTUBE, 5, 10),
    "1d-steps": ("-DONE_D_SHOCKTUBE -DINDIVIDUAL_TIMESTEPS -DOMP=2", SHOCKTUBE, 5, 10),
    "2d-visc-ac": ("-DTWO_D_KH -DREDUCEVISC -DAC -DINDIVIDUAL_TIMESTEPS -DOMP=2",
                   scene_params("kh/kh3.param", "REDUCEVISC AC", Ngrid=32, MaxTime=0.3),
                   1, 3),
    "3d": ("-DTHREE_D_SEDOV -DINDIVIDUAL_TIMESTEPS -DOMP=2",
           scene_params("sedov/sedov.param", Ngrid=16, MaxTime=0.02), 1, 2),
    # GSPH: a sleeping particle's gradients are those of its last update, which every
    # particle has at an output
    "3d-gsph": ("-DTHREE_D_SEDOV -DGSPH -DINDIVIDUAL_TIMESTEPS -DOMP=2",
                scene_params("sedov/sedov_gsph.param", "GSPH", Ngrid=16, MaxTime=0.02), 1, 2),
    # IAD: a sleeping particle's moment matrix is that of its last update (the tube:
    # at KH's small Ngrid every particle is in one bin, and none sleeps)
    "1d-iad": ("-DONE_D_SHOCKTUBE -DIAD -DINDIVIDUAL_TIMESTEPS -DOMP=2", SHOCKTUBE, 5, 10),
    "3d-refresh": ("-DTHREE_D_SEDOV -DINDIVIDUAL_TIMESTEPS -DREFRESH_SLEEPERS -DOMP=2",
                   scene_params("sedov/sedov.param", Ngrid=16, MaxTime=0.02), 1, 2),
    # Cullen & Dehnen: each particle's alpha changes at its own updates
    "2d-cd-ac": ("-DTWO_D_KH -DCULLEN_DEHNEN -DAC -DWENDLAND_C4 -DINDIVIDUAL_TIMESTEPS -DOMP=2",
                 scene_params("kh/kh_mcnally_cd.param", "TWO_D_KH CULLEN_DEHNEN AC",
                              Ngrid=24, MaxTime=0.15), 1, 3),
}
NEVER_GLOBAL_CASES = {"1d-steps", "1d-iad"}


@pytest.mark.parametrize("case", list(INDIVIDUAL_CASES))
def test_restart_individual_timesteps_bit_for_bit(build, build_individual, tmp_path, case):
    opt, values, restart_k, last_k = INDIVIDUAL_CASES[case]
    variant = build_individual(opt) if case in NEVER_GLOBAL_CASES else build(opt)
    full, cut = assert_restart_identical(variant, tmp_path, values, restart_k, last_k)
    log = values["OutputFileBase"] + "_conservation.txt"
    assert read_bytes(os.path.join(str(full), log)) == read_bytes(os.path.join(str(cut), log))


# The slides' KH at Ngrid 24 with individual steps takes individual steps in the
# intervals to t = 0.1, 0.4 and 0.5 and the global step in those to 0.2 and 0.3 (the
# global step would update no more particles there: csrc/integrate_individual.c,
# choose_steps)
KH_MIXED = scene_params("kh/kh.param", Ngrid=24, MaxTime=0.5)


def interval_kinds(stdout, npart):
    """For each output interval, "global" when every step updated every particle."""
    kinds, last = [], (0, 0)
    for line in stdout.splitlines():
        if line.startswith("t = ") and "updates" in line:
            now = (output_number(line, "step"), output_number(line, "updates"))
            if now[0] > last[0]:
                steps, updates = now[0] - last[0], now[1] - last[1]
                kinds.append("global" if updates == steps * npart else "individual")
            last = now
    return kinds


@pytest.mark.parametrize("restart_k", [1, 3])
def test_restart_between_global_and_individual_intervals(build, tmp_path, restart_k):
    """A restart at an output before an interval of global steps (1) and after one (3)
    continues bit for bit: the choice of the next interval's steps is made from what
    the restart file holds (the bins and dt), and after a global interval the bins are
    those its last step gave."""
    variant = build("-DTWO_D_KH -DINDIVIDUAL_TIMESTEPS -DOMP=2")
    full, cut = assert_restart_identical(variant, tmp_path, KH_MIXED, restart_k, 5)
    with open(os.path.join(str(full), "kh_0.txt")) as f:
        npart = sum(1 for line in f if not line.startswith("#"))
    result = run(variant, full, "kh.param")
    assert interval_kinds(result.stdout, npart) == \
        ["individual", "global", "global", "individual", "individual"]
    log = "kh_conservation.txt"
    assert read_bytes(os.path.join(str(full), log)) == read_bytes(os.path.join(str(cut), log))


@pytest.fixture(scope="module")
def finished_tube(build, tmp_path_factory):
    folder = tmp_path_factory.mktemp("finished_tube")
    param = prepare(folder, SHOCKTUBE)
    result = run(build(PLAIN), folder, param)
    assert result.returncode == 0, result.stderr
    return folder


def _copy_run(src, dst):
    shutil.copytree(str(src), str(dst))
    return dst


def test_restart_with_changed_physics_is_refused(build, finished_tube, tmp_path):
    folder = _copy_run(finished_tube, tmp_path / "run")
    write_param(str(folder), "shocktube.param", **dict(SHOCKTUBE, ArtBulkViscConst=0.5))
    before = {p: read_bytes(p) for p in glob.glob(os.path.join(str(folder), "*"))}
    result = run(build(PLAIN), folder, "shocktube.param", "--restart", "shocktube_5.txt")
    assert_one_error_line(result, 2, "ArtBulkViscConst", "shocktube_5.txt", "1.0", "0.5")
    after = {p: read_bytes(p) for p in glob.glob(os.path.join(str(folder), "*"))}
    assert after == before, "a refused restart must not touch the run's files"


def test_restart_with_a_damaged_time_bin_is_refused(build, tmp_path):
    """Individual steps: a restart file whose time bin lies outside 0..TIMEBIN_MAX
    (the core counts particles per bin and takes 2^(TIMEBIN_MAX - bin) ticks a step)
    is refused with one line naming the file, the particle and the bin, and nothing
    in the run's folder changes."""
    opt = "-DONE_D_SHOCKTUBE -DINDIVIDUAL_TIMESTEPS -DOMP=2"
    variant = build(opt)
    folder = tmp_path / "run"
    param = prepare(folder, dict(SHOCKTUBE, MaxTime=0.05))
    assert run(variant, folder, param).returncode == 0
    restart = os.path.join(str(folder), "shocktube_2.restart.npz")
    with np.load(restart) as saved:
        fields = {key: saved[key] for key in saved.files}
    fields["TimeBin"][7] = variant.module().TIMEBIN_MAX + 1
    np.savez(restart, **fields)
    before = {p: read_bytes(p) for p in glob.glob(os.path.join(str(folder), "*"))}
    result = run(variant, folder, param, "--restart", "shocktube_2.txt")
    assert_one_error_line(result, 2, "shocktube_2.txt", f"ID {fields['ID'][7]}",
                          "time bin 53", "damaged")
    after = {p: read_bytes(p) for p in glob.glob(os.path.join(str(folder), "*"))}
    assert after == before, "a refused restart must not touch the run's files"


def test_restart_with_changed_maxtime_is_allowed(build, finished_tube, tmp_path):
    folder = _copy_run(finished_tube, tmp_path / "run")
    write_param(str(folder), "shocktube.param", **dict(SHOCKTUBE, MaxTime=0.12))
    result = run(build(PLAIN), folder, "shocktube.param", "--restart", "shocktube_10.txt")
    assert result.returncode == 0, result.stderr
    assert os.path.exists(snapshot_path(folder, "shocktube", 12))


def test_restart_on_a_build_with_other_options_is_refused(build, finished_tube, tmp_path):
    """A snapshot of the plain 1-D build, restarted on the REDUCEVISC + AC build (with a
    parameter file that build accepts): refused, naming both option sets."""
    folder = _copy_run(finished_tube, tmp_path / "run")
    write_param(str(folder), "shocktube.param",
                **dict(SHOCK_AC, OutputFileBase="shocktube"))
    result = run(build(ONE_D_AC), folder, "shocktube.param", "--restart", "shocktube_5.txt")
    # the snapshot's build, and this build
    assert_one_error_line(result, 2, "ONE_D_SHOCKTUBE SYSTYPE=with_omp OMP=2", "REDUCEVISC")
    assert "AC" in result.stderr.split()
    assert not os.path.exists(snapshot_path(folder, "shocktube", 11))
