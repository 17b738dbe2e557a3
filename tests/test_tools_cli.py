"""`python ../sph compare|plot|khmode|regress ARGS` in a scene folder (sph.cli), the KH
movie and the Sedov slice of sph.plot (sph.movie).

The scene folders are made in a temporary project: sph/ holds copies of the package's
Python files only (nothing built, and no sph.regress unless a test puts one there), the
scene folders small snapshots written here, and the subprocesses run without
PYTHONPATH, as a participant's shell after `cd shocktube` has it.
"""
import glob
import io
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from conftest import PLAIN, ROOT, SHOCKTUBE, write_param
from sph import cli, movie, plot
from sph.snapshot import read_snapshot, write_snapshot

GAMMA = 5.0 / 3.0
KH_TIMES = {"kh_2.txt": (0.2, 1.0), "kh_9.txt": (0.9, 2.0), "kh_10.txt": (1.0, 3.0)}
KH_SEED = 0.01   # amplitude of vy = A sin(4 pi x): khmode's M is A
V_OFFSET = 0.01  # the 1-D snapshot's v is the exact solution's plus this


def env_without_pythonpath(**extra):
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    env.update(extra)
    return env


def sph_in(folder, *args, **env):
    """`python ../sph ARGS` with cwd `folder`, as typed in a scene folder."""
    return subprocess.run([sys.executable, "../sph", *args], cwd=folder,
                          env=env_without_pythonpath(**env), capture_output=True,
                          text=True, timeout=300)


def copy_package(target, without=("regress.py",)):
    os.makedirs(target)
    for path in glob.glob(os.path.join(ROOT, "sph", "*.py")):
        if os.path.basename(path) not in without:
            shutil.copy(path, target)


def write_1d(path, solution):
    """The exact solution sampled at 801 points, v shifted by V_OFFSET."""
    _, ref = read_snapshot(solution)
    x = np.linspace(-0.4, 0.4, 801)
    rho, p = (np.interp(x, ref["x"], ref[c]) for c in ("rho", "P"))
    v = np.interp(x, ref["x"], ref["v"]) + V_OFFSET
    data = np.column_stack([x, v, rho, p / ((GAMMA - 1) * rho), p])
    write_snapshot(path, "x v rho u P".split(), data, 0.1, 1, "ONE_D_SHOCKTUBE",
                   {"Gamma": GAMMA})


def write_2d(path, time, rho, n=16):
    """A uniform density `rho` on an n x n lattice of the unit box, vy seeded."""
    x, y = (c.ravel() for c in np.meshgrid((np.arange(n) + 0.5) / n,
                                           (np.arange(n) + 0.5) / n))
    one = np.ones_like(x)
    vy = KH_SEED * np.sin(4 * np.pi * x)
    data = np.column_stack([x, y, 0 * x, vy, rho * one, 2.5 / ((GAMMA - 1) * rho) * one,
                            2.5 * one])
    write_snapshot(path, "x y vx vy rho u P".split(), data, time, 1, "TWO_D_KH",
                   {"Gamma": GAMMA})


def lattice_3d(n=8):
    """Positions of the Sedov scene's n^3 lattice in [-0.5, 0.5]^3."""
    c = (np.arange(n) + 0.5) / n - 0.5
    return [a.ravel() for a in np.meshgrid(c, c, c, indexing="ij")]


def write_3d(path, rho, time=0.04):
    x, y, z = lattice_3d(round(len(rho) ** (1 / 3)))
    r = np.sqrt(x * x + y * y + z * z)
    zero, p = 0 * x, 1e-6 * np.ones_like(x)
    data = np.column_stack([x, y, z, zero, zero, zero, rho, p / ((GAMMA - 1) * rho), p,
                            r, zero])
    write_snapshot(path, "x y z vx vy vz rho u P r vr".split(), data, time, 1,
                   "THREE_D_SEDOV", {"Gamma": GAMMA})


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A checkout with nothing built and three scene folders of small snapshots."""
    root = tmp_path_factory.mktemp("project")
    copy_package(root / "sph")
    for scene in ("shocktube", "kh", "sedov"):
        (root / scene).mkdir()
    shutil.copy(os.path.join(ROOT, "shocktube", "solution.txt"), root / "shocktube")
    write_1d(str(root / "shocktube" / "shocktube_10.txt"), root / "shocktube" / "solution.txt")
    for name, (time, rho) in KH_TIMES.items():
        write_2d(str(root / "kh" / name), time, rho)
    (root / "kh" / "kh_conservation.txt").write_text(
        "# sph conservation log\n# columns time step mass\n0 0 1.5\n")
    shutil.copy(os.path.join(ROOT, "sedov", "sedov_raw"), root / "sedov")
    write_3d(str(root / "sedov" / "sedov_4.txt"), np.ones(8 ** 3))
    shutil.copy(os.path.join(ROOT, "shocktube", "shocktube.param"), root / "shocktube")
    return root


def test_the_scene_folder_alone_does_not_import_sph(project):
    """The situation of the slides: `python -m sph.compare` cannot find the package."""
    probe = subprocess.run([sys.executable, "-c", "import sph"], cwd=project / "shocktube",
                           env=env_without_pythonpath(), capture_output=True, text=True)
    if probe.returncode == 0:
        pytest.skip("sph is installed here, so the scene folder finds it anyway")
    assert "No module named 'sph'" in probe.stderr


def test_compare_in_a_scene_folder(project):
    result = sph_in(project / "shocktube", "compare", "shocktube_10.txt", "solution.txt")
    assert result.returncode == 0, result.stderr
    assert f"L1(v) = {V_OFFSET:.3e}" in result.stdout
    assert "L1(rho) = 0.000e+00" in result.stdout


def test_compare_exit_status_passes_through(project):
    result = sph_in(project / "shocktube", "compare", "shocktube_10.txt", "solution.txt",
                    "--max", "1e-3")
    assert result.returncode == 1  # compare's own status: L1(v) exceeds --max
    assert "exceeds --max" in result.stderr


def test_python_m_sph_and_the_entry_point_dispatch_the_same(project, monkeypatch, capsys):
    result = subprocess.run([sys.executable, "-m", "sph", "compare",
                             "shocktube/shocktube_10.txt", "shocktube/solution.txt"],
                            cwd=project, env=env_without_pythonpath(),
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    # the installed `sph` command calls cli.main() with the arguments in sys.argv
    monkeypatch.chdir(project / "shocktube")
    monkeypatch.setattr(sys, "argv", ["sph", "compare", "shocktube_10.txt", "solution.txt"])
    assert cli.main() == 0
    assert capsys.readouterr().out == result.stdout


def test_khmode_in_a_scene_folder(project):
    kh = sph_in(project / "kh", "khmode", *KH_TIMES)
    assert kh.returncode == 0, kh.stderr
    amplitudes = [float(line.split()[2]) for line in kh.stdout.splitlines()
                  if line.split()[:1] == ["kh"]]
    assert amplitudes == pytest.approx([KH_SEED] * len(KH_TIMES), rel=1e-3)


def test_a_run_needs_the_build_the_tools_do_not(project):
    result = sph_in(project / "shocktube", "shocktube.param")
    assert result.returncode == 2
    assert "not built" in result.stderr


def test_help_lists_the_tools_and_each_tool_has_its_own(project, capsys):
    top = sph_in(project / "shocktube", "--help")
    assert top.returncode == 0
    for name in cli.TOOLS:
        assert f"  {name} " in top.stdout, name
    compare = sph_in(project / "shocktube", "compare", "--help")
    assert compare.returncode == 0 and "--window" in compare.stdout
    for name, option in (("plot", "--movie"), ("khmode", "--runs")):  # in this process:
        with pytest.raises(SystemExit) as done:                       # matplotlib is slow
            cli.main([name, "--help"])                                # to import
        assert done.value.code == 0
        out = capsys.readouterr().out
        assert f"usage: sph {name}" in out and option in out, name


def test_a_missing_regress_module_is_named_and_breaks_nothing(project):
    result = sph_in(project / "shocktube", "regress", "anything")
    assert result.returncode == 2
    assert result.stderr.strip() == ("sph: error: `sph regress` needs sph.regress, which "
                                     "this checkout does not have")


def test_regress_gets_its_arguments(tmp_path):
    copy_package(tmp_path / "sph")
    (tmp_path / "sph" / "regress.py").write_text(
        "def main(argv=None):\n    print('regress', argv)\n    return 3\n")
    (tmp_path / "scene").mkdir()
    result = sph_in(tmp_path / "scene", "regress", "a", "--b")
    assert result.returncode == 3
    assert result.stdout.strip() == "regress ['a', '--b']"


def test_a_parameter_file_still_runs(build, tmp_path):
    """With a build: `python ../sph plot.param` (a tool's name, but a file) is a run,
    and so is --restart."""
    os.symlink(build(PLAIN).lib + "/sph", tmp_path / "sph")
    scene = tmp_path / "shocktube"
    scene.mkdir()
    write_param(scene, "plot.param", **dict(SHOCKTUBE, OutputFileBase="plot", Ngrid=80,
                                            MaxTime=0.02))
    first = sph_in(scene, "plot.param", OMP_NUM_THREADS="1")
    assert first.returncode == 0, first.stderr
    assert (scene / "plot_2.txt").exists()
    again = sph_in(scene, "plot.param", "--restart", "plot_1.txt", OMP_NUM_THREADS="1")
    assert again.returncode == 0, again.stderr


def green(frame):
    return float(np.asarray(frame.convert("RGB"))[:, :, 1].mean())


def test_movie_has_a_frame_per_snapshot_in_time_order(project):
    """kh_*.txt lists kh_10 before kh_2 and catches kh_conservation.txt; the movie
    leaves the log out and orders by time.  The densities grow with time, and on one
    colour scale (viridis, whose green grows with the value) so does each frame's
    green."""
    result = sph_in(project / "kh", "plot", *sorted(glob.glob(str(project / "kh" / "kh_*.txt"))),
                    "--movie", "kh.gif")
    assert result.returncode == 0, result.stderr
    assert "kh_conservation.txt is no snapshot; left out" in result.stderr
    gif = Image.open(project / "kh" / "kh.gif")
    assert gif.n_frames == len(KH_TIMES)
    greens = []
    for k in range(gif.n_frames):
        gif.seek(k)
        greens.append(green(gif))
    assert greens == sorted(greens) and greens[0] + 20 < greens[-1], greens


def test_mp4_without_ffmpeg_names_the_fix(monkeypatch):
    monkeypatch.setattr(movie.animation.FFMpegWriter, "isAvailable", classmethod(lambda cls: False))
    with pytest.raises(movie.MovieError, match="ffmpeg"):
        movie.movie_writer("kh.mp4")
    with pytest.raises(movie.MovieError, match=r"\.gif or an \.mp4"):
        movie.movie_writer("kh.avi")


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_only_on_a_terminal():
    terminal, log = Terminal(), io.StringIO()
    assert list(movie.with_progress([1, 2, 3], "frames", terminal, after=0)) == [1, 2, 3]
    assert list(movie.with_progress([1, 2, 3], "frames", log, after=0)) == [1, 2, 3]
    assert terminal.getvalue().endswith("] 3/3\n") and "\r" in terminal.getvalue()
    assert log.getvalue() == ""


def slab_case():
    """8^3 lattice: the two planes z = +-1/16 around z = 0 at rho = 2, the rest at 1,
    except one rarefied particle (rho 0.01) at z = 5/16, whose cube reaches z = 0."""
    x, y, z = lattice_3d(8)
    rho = np.where(np.abs(z) < 0.1, 2.0, 1.0)
    sparse = np.flatnonzero(np.isclose(z, 5 / 16))[0]
    rho[sparse] = 0.01
    return {"x": x, "y": y, "z": z, "rho": rho}, sparse


def test_slice_selects_the_plane_s_particles():
    cols, sparse = slab_case()
    view, sides = plot.slab(cols, 0.0)
    expected = (np.abs(cols["z"]) < 0.1) | (np.arange(len(cols["z"])) == sparse)
    assert np.array_equal(np.sort(view["z"]), np.sort(cols["z"][expected]))
    # sides: the cube root of each one's share of the box, (1/rho) / sum(1/rho)
    share = (1 / cols["rho"]) / np.sum(1 / cols["rho"])
    assert sides == pytest.approx(np.cbrt(share[expected]))
    with pytest.raises(plot.PlotError, match="no particle near"):
        plot.slab(cols, 5.0)


def test_slice_map_shows_only_the_plane(project):
    cols, sparse = slab_case()
    cols["rho"][sparse] = 1.0  # without the far particle: the map is the two planes'
    view, sides = plot.slab(cols, 0.0)
    image = plot.render_map(view, "rho", npix=64, box=plot.SEDOV_BOX, sides=sides)
    assert np.all(image == 2.0)


def test_slice_command_with_the_shock_circle(project, monkeypatch, capsys):
    monkeypatch.chdir(project / "sedov")
    assert cli.main(["plot", "sedov_4.txt", "--slice", "--reference", "sedov_raw",
                     "--out", "slice.png"]) == 0
    assert os.path.getsize("slice.png") > 0
    assert cli.main(["plot", "sedov_4.txt", "--slice", "0.7"]) == 2  # outside the box
    assert "no particle near the plane z = 0.7" in capsys.readouterr().err


def test_slice_and_movie_refuse_the_wrong_dimension(project, capsys):
    kh = str(project / "kh" / "kh_2.txt")
    assert plot.main([kh, "--slice", "0"]) == 2
    assert "--slice needs 3-D snapshots" in capsys.readouterr().err
    tube = str(project / "shocktube" / "shocktube_10.txt")
    assert plot.main([tube, "--movie", str(project / "m.gif")]) == 2
    assert "--movie needs 2-D snapshots" in capsys.readouterr().err
