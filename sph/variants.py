"""Builds of the C core with given OPT flags, each in a folder of its own.

Used by the tests (tests/.builds) and the benchmarks: a Build compiles with
`setup.py build` into its folder, never touching the in-place build in sph/, so
several option sets can be used side by side.

    b = Build("-DTHREE_D_SEDOV -DREDUCEVISC -DOMP=2", base="tests/.builds").ensure()
    b.run("sedov2.param", cwd="somewhere")    # python -m sph with that build
"""
import fcntl
import filecmp
import functools
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WRAPPER = os.path.join(ROOT, "sph", "_sph.pyx")


@functools.lru_cache(maxsize=None)
def built(opt, systype="with_omp", base=os.path.join(ROOT, "tests", ".builds")):
    """Build(opt, systype, base), compiled once per process."""
    return Build(opt, systype, base).ensure()


def newer(path, than):
    """Whether path exists and was modified after `than`."""
    return os.path.exists(path) and os.path.getmtime(path) > os.path.getmtime(than)


def refresh(source, target):
    """Make target a copy of source, through a temporary file and a rename."""
    if os.path.exists(target) and filecmp.cmp(source, target, shallow=False):
        return
    temporary = f"{target}.{os.getpid()}.tmp"
    shutil.copy2(source, temporary)
    os.replace(temporary, target)


class Build:
    def __init__(self, opt, systype="with_omp", base=os.path.join(ROOT, "tests", ".builds")):
        self.opt = opt
        self.systype = systype
        key = hashlib.sha1(f"{opt}|{systype}".encode()).hexdigest()[:10]
        self.base = os.path.join(base, key)
        self.lib = os.path.join(self.base, "lib")
        # Cython's C of the wrapper (setup.py: cython_folder), and the copy the builds
        # under one base share: it depends on sph/_sph.pyx alone, not on OPT
        self.wrapper_c = os.path.join(self.base, "tmp", "cython", "sph", "_sph.c")
        self.shared_wrapper_c = os.path.join(base, "cython", "_sph.c")

    def compile(self):
        env = dict(os.environ, OPT=self.opt, SYSTYPE=self.systype)
        cmd = [sys.executable, "setup.py", "-q", "build", "--build-base", self.base,
               "--build-lib", self.lib, "--build-temp", os.path.join(self.base, "tmp")]
        return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)

    def seed_wrapper(self):
        """A build without Cython's C of the wrapper gets the copy another build left,
        if that is newer than sph/_sph.pyx: cythonize then takes it as up to date,
        which saves the build 3 of its 10 s (the test suite makes about 90 builds)."""
        if not os.path.exists(self.wrapper_c) and newer(self.shared_wrapper_c, WRAPPER):
            os.makedirs(os.path.dirname(self.wrapper_c), exist_ok=True)
            refresh(self.shared_wrapper_c, self.wrapper_c)

    def share_wrapper(self):
        """Leave this build's C of the wrapper for the others (refresh keeps a copy
        that holds the same text, so the builds do not rewrite it in turn)."""
        if newer(self.wrapper_c, WRAPPER):
            os.makedirs(os.path.dirname(self.shared_wrapper_c), exist_ok=True)
            refresh(self.wrapper_c, self.shared_wrapper_c)

    def ensure(self):
        """Compile (if anything changed) and refresh the Python sources.  Several
        processes may ensure the same build at once (the test suite's pytest-xdist
        workers): a lock makes them take turns, and a source is replaced by a rename,
        so a run that is importing it never reads half a file."""
        os.makedirs(os.path.dirname(self.base), exist_ok=True)
        with open(self.base + ".lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            self.seed_wrapper()
            result = self.compile()
            if result.returncode != 0:
                raise RuntimeError(f"build with OPT='{self.opt}' failed:\n{result.stderr}")
            self.share_wrapper()
            # the build copies sph/*.py; refresh them so the tests run the current sources
            for name in os.listdir(os.path.join(ROOT, "sph")):
                if name.endswith(".py"):
                    refresh(os.path.join(ROOT, "sph", name), os.path.join(self.lib, "sph", name))
        return self

    def env(self, **extra):
        env = dict(os.environ, PYTHONPATH=self.lib)
        env.pop("OPT", None)
        env.update(extra)
        return env

    def run(self, param_file, cwd, threads=None, timeout=600):
        extra = {"OMP_NUM_THREADS": str(threads)} if threads else {}
        return subprocess.run([sys.executable, "-m", "sph", param_file], cwd=cwd,
                              env=self.env(**extra), capture_output=True, text=True,
                              timeout=timeout)

    def module(self):
        folder = os.path.join(self.lib, "sph")
        path = next(os.path.join(folder, f) for f in os.listdir(folder)
                    if f.startswith("_sph") and f.endswith(".so"))
        name = f"variant_{os.path.basename(self.base)}._sph"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
