"""Regenerate the figures of the README: the slides' three runs of each scene.

    python docs/make_figures.py [--scene NAME|all]     (NAME: a key of RUNS below)

Each run uses the parameter file of the slides with its own build (sph.variants), in
a temporary folder; the pictures go to docs/<scene>/ (mcnally: McNally et al.'s
smooth KH state, kh/kh_mcnally*.param, against kh/kh_reference.txt, into docs/kh/;
shocktube_gsph: plain and Godunov SPH's shock_gsph at the contact, into docs/shocktube/;
sedov_gsph: sedov, sedov3 and sedov_gsph, their binned v_r against the exact
solution, into docs/sedov/; kh_movie: the density movie of kh.param, `sph plot
--movie`, and sedov_slice: the density in the plane z = 0 of sedov.param at t = 0.04,
`sph plot --slice`, into docs/tutorial/).
KH at Ngrid 128 to t = 2 takes a few minutes on 2 cores, Sedov at Ngrid 32 about a
minute.
"""
import argparse
import glob
import os
import shutil
import subprocess
import sys
import tempfile

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from sph import sedov_exact  # noqa: E402
from sph.compare import binned_means, load  # noqa: E402
from sph.variants import built  # noqa: E402

RUNS = {
    "shocktube": [("shocktube", "-DONE_D_SHOCKTUBE"),
                  ("shock_variable_alpha", "-DONE_D_SHOCKTUBE -DREDUCEVISC"),
                  ("shock_ac", "-DONE_D_SHOCKTUBE -DREDUCEVISC -DAC")],
    "kh": [("kh", "-DTWO_D_KH"), ("kh2", "-DTWO_D_KH -DREDUCEVISC"),
           ("kh3", "-DTWO_D_KH -DREDUCEVISC -DAC")],
    # McNally et al. 2012's smooth state against the grid code (kh/kh_reference.txt)
    "mcnally": [("kh_mcnally", "-DTWO_D_KH"), ("kh_mcnally2", "-DTWO_D_KH -DREDUCEVISC"),
                ("kh_mcnally3", "-DTWO_D_KH -DREDUCEVISC -DAC"),
                ("kh_mcnally_wendland", "-DTWO_D_KH -DREDUCEVISC -DAC -DWENDLAND_C4")],
    "sedov": [("sedov", "-DTHREE_D_SEDOV"), ("sedov2", "-DTHREE_D_SEDOV -DREDUCEVISC"),
              ("sedov3", "-DTHREE_D_SEDOV -DREDUCEVISC -DAC")],
    "shocktube_gsph": [("shocktube", "-DONE_D_SHOCKTUBE"),
                       ("shock_gsph", "-DONE_D_SHOCKTUBE -DGSPH")],
    "sedov_gsph": [("sedov", "-DTHREE_D_SEDOV"), ("sedov3", "-DTHREE_D_SEDOV -DREDUCEVISC -DAC"),
                   ("sedov_gsph", "-DTHREE_D_SEDOV -DGSPH")],
    "kh_movie": [("kh", "-DTWO_D_KH")],
    "sedov_slice": [("sedov", "-DTHREE_D_SEDOV")],
}
LABELS = ["plain", "REDUCEVISC", "REDUCEVISC+AC"]


def python(*args, cwd):
    env = dict(os.environ, PYTHONPATH=ROOT)
    subprocess.run([sys.executable, *args], cwd=cwd, env=env, check=True)


# where a figure set's parameter files are, and (OUT) its figures, if not docs/FOLDER
FOLDER = {"mcnally": "kh", "shocktube_gsph": "shocktube", "sedov_gsph": "sedov",
          "kh_movie": "kh", "sedov_slice": "sedov"}
OUT = {"kh_movie": "tutorial", "sedov_slice": "tutorial"}


def sedov_vr_figure(paths, labels, out, nbins=40):
    """Binned v_r(r) of Sedov snapshots (mean and the scatter, one standard deviation,
    of each radial bin) against the exact solution at the snapshots' time: the
    velocity field is where standard SPH's zeroth-order error shows."""
    header, _ = load(paths[0])
    t, gamma = float(header["time"]), float(header["params"]["Gamma"])
    r_s = sedov_exact.shock_radius(t, gamma=gamma)
    edges = np.linspace(0.0, 1.5 * r_s, nbins + 1)
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    for k, (path, label) in enumerate(zip(paths, labels)):
        cols = load(path)[1]
        centres, means, _ = binned_means(cols["r"], {"vr": cols["vr"],
                                                     "vr2": cols["vr"] ** 2}, edges)
        spread = np.sqrt(np.maximum(means["vr2"] - means["vr"] ** 2, 0.0))
        ax.fill_between(centres, means["vr"] - spread, means["vr"] + spread,
                        color=f"C{k}", alpha=0.2, lw=0)
        ax.plot(centres, means["vr"], "o-", color=f"C{k}", ms=3, label=label)
    r = np.linspace(1e-4, edges[-1], 2000)
    ax.plot(r, sedov_exact.profile(r, t, gamma=gamma)[1], "k-", lw=1, label="exact")
    ax.set_xlabel("r")
    ax.set_ylabel("v_r (bin mean, band: one standard deviation)")
    ax.set_title(f"Sedov, Ngrid {round(len(cols['r']) ** (1 / 3))}, t = {t:g}")
    ax.legend()
    fig.savefig(out, dpi=80)
    plt.close(fig)


def run_scene(scene, work):
    for name, opt in RUNS[scene]:
        build = built(opt + " -DOMP=2", base=os.path.join(ROOT, "benchmarks", ".builds"))
        shutil.copy(os.path.join(ROOT, FOLDER.get(scene, scene), name + ".param"), work)
        result = build.run(name + ".param", work, timeout=7200)
        if result.returncode != 0:
            raise RuntimeError(result.stderr)
        print(result.stdout.strip().splitlines()[-1])


def figures(scene, work):
    out = os.path.join(ROOT, "docs", OUT.get(scene, FOLDER.get(scene, scene)))
    os.makedirs(out, exist_ok=True)
    names = [name for name, _ in RUNS[scene]]
    if scene == "shocktube":
        python("-m", "sph.plot", *[f"{n}_10.txt" for n in names], "--reference",
               os.path.join(ROOT, "shocktube", "solution.txt"), "--xlim", "-0.05", "0.2",
               "--labels", *LABELS, "--out", os.path.join(out, "contact.png"), cwd=work)
    elif scene == "kh":
        python("-m", "sph.khmode", "--runs", *names,
               "--table", os.path.join(out, "kh_modes.txt"),
               "--plot", os.path.join(out, "kh_mode_amplitude.png"),
               "--density", os.path.join(out, "kh_density_128.png"),
               "--pressure", os.path.join(out, "kh_pressure_t1_128.png"), cwd=work)
    elif scene == "mcnally":
        python("-m", "sph.khmode", "--runs", *names,
               "--reference", os.path.join(ROOT, "kh", "kh_reference.txt"),
               "--table", os.path.join(out, "kh_mcnally_modes.txt"),
               "--plot", os.path.join(out, "kh_mcnally_modes.png"), cwd=work)
        python("-m", "sph.khmode", "--runs", names[-1], "--times", "1.5", "2",
               "--density", os.path.join(out, "kh_mcnally_density.png"),
               "--reference-density", os.path.join(out, "kh_reference_rho.npz"), cwd=work)
    elif scene == "shocktube_gsph":
        python("-m", "sph.plot", *[f"{n}_10.txt" for n in names], "--reference",
               os.path.join(ROOT, "shocktube", "solution.txt"), "--xlim", "-0.05", "0.2",
               "--labels", "plain", "GSPH", "--out", os.path.join(out, "contact_gsph.png"),
               cwd=work)
    elif scene == "kh_movie":  # the snapshots in glob's order: plot sorts them by time
        python("-m", "sph", "plot", *glob.glob(os.path.join(work, "kh_[0-9]*.txt")),
               "--movie", os.path.join(out, "kh_density.gif"), cwd=work)
    elif scene == "sedov_slice":
        python("-m", "sph", "plot", "sedov_4.txt", "--slice", "0", "--reference",
               os.path.join(ROOT, "sedov", "sedov_raw"),
               "--out", os.path.join(out, "sedov_slice.png"), cwd=work)
    elif scene == "sedov_gsph":
        sedov_vr_figure([os.path.join(work, f"{n}_4.txt") for n in names],
                        ["plain", "REDUCEVISC+AC", "GSPH"], os.path.join(out, "sedov_gsph_vr.png"))
    else:
        python("-m", "sph.plot", *[f"{n}_4.txt" for n in names], "--reference",
               os.path.join(ROOT, "sedov", "sedov_raw"), "--labels", *LABELS,
               "--out", os.path.join(out, "sedov_32.png"), cwd=work)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scene", choices=list(RUNS) + ["all"], default="all")
    args = parser.parse_args(argv)
    for scene in (list(RUNS) if args.scene == "all" else [args.scene]):
        with tempfile.TemporaryDirectory(prefix=f"sphfig_{scene}_") as work:
            run_scene(scene, work)
            figures(scene, work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
