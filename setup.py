"""Build the extension sph._sph from the Cython wrapper and csrc/*.c.

The OPT flags (environment variable OPT, as the Makefile exports it) become C macros of
the core; SYSTYPE "with_omp" compiles with OpenMP, "without_omp" serially.  A change of
OPT or SYSTYPE forces a full rebuild, so no stale module survives.

    OPT="-DTWO_D_KH -DAC" python setup.py build_ext --inplace
"""
import glob
import os
import sys

try:  # the build requirements: without them, one line naming the fix
    import numpy  # noqa: F401
    from Cython.Build import cythonize
    from setuptools import Extension, setup
    from setuptools.command.build_ext import build_ext
except ImportError as err:
    sys.exit(f"sph build: {err.name} is not installed: run `make deps` "
             "(pip install -r requirements.txt) first")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sph.buildopts import OptError, parse_opt, parse_systype  # noqa: E402

DEFAULT_OPT = "-DONE_D_SHOCKTUBE -DOMP=2"


def build_configuration():
    opt = os.environ.get("OPT", DEFAULT_OPT)
    try:
        flags = parse_opt(opt)
        systype = parse_systype(os.environ.get("SYSTYPE", "with_omp"))
    except OptError as err:
        sys.exit(f"sph build: {err}")
    return flags, systype


# Cython's C output of the thin wrapper (sph/_sph.pyx, 1.4 MB of C, most of it the
# memoryview support) compiles without optimisation: at -O3 -g it took 13 of a build's
# 21 s, at -O0 2 s, and nothing in it runs per particle.  The core keeps -O3 -g.
WRAPPER_FLAGS = ["-O0", "-g0"]


class BuildExtForcedOnOptChange(build_ext):
    """Rebuild everything when OPT or SYSTYPE differ from the last build in this folder;
    the wrapper's C is compiled with WRAPPER_FLAGS after the core's flags."""

    def build_extensions(self):
        compile_source = getattr(self.compiler, "_compile", None)
        if compile_source is not None:  # distutils' per-source hook, if this one has it
            def compile_with_wrapper_flags(obj, src, ext, cc_args, extra_postargs, pp_opts):
                if os.path.basename(src) == "_sph.c":
                    extra_postargs = list(extra_postargs) + WRAPPER_FLAGS
                compile_source(obj, src, ext, cc_args, extra_postargs, pp_opts)
            self.compiler._compile = compile_with_wrapper_flags
        super().build_extensions()

    def run(self):
        flags, systype = build_configuration()
        signature = repr((sorted(flags.items()), systype))
        stamp = os.path.join(self.build_temp, "sph-opt.stamp")
        if not os.path.exists(stamp) or open(stamp).read() != signature:
            self.force = True
        super().run()
        os.makedirs(self.build_temp, exist_ok=True)
        with open(stamp, "w") as f:
            f.write(signature)


def extension():
    flags, systype = build_configuration()
    macros = [(name, value) for name, value in flags.items()]
    # -fno-math-errno: sqrt compiles to one instruction (no errno path); results
    # are unchanged.  -ffp-contract=off: no fused multiply-adds where the machine has
    # them, so that one formula gives one result wherever it is inlined (tree.c's
    # transpose relies on it).  No -march: the same numbers on every x86-64 machine.
    compile_args = ["-O3", "-g", "-std=gnu11", "-fno-math-errno", "-ffp-contract=off",
                    "-Wall", "-Wno-unused-function"]
    link_args = []
    if systype == "with_omp":
        compile_args.append("-fopenmp")
        link_args.append("-fopenmp")
    else:
        # the omp pragmas are unused serially, but for "omp simd" (hydro.c)
        compile_args += ["-fopenmp-simd", "-Wno-unknown-pragmas"]
    return Extension(
        "sph._sph",
        sources=["sph/_sph.pyx"] + sorted(glob.glob("csrc/*.c")),
        include_dirs=["csrc"],
        depends=sorted(glob.glob("csrc/*.h")),
        define_macros=macros,
        extra_compile_args=compile_args,
        extra_link_args=link_args,
    )


def cython_folder():
    """Cython's C output goes into this build's own temporary folder, so that builds
    in different folders (the tests' variants) never share a generated file."""
    for k, arg in enumerate(sys.argv):
        if arg.startswith("--build-temp="):
            return os.path.join(arg.split("=", 1)[1], "cython")
        if arg in ("--build-temp", "-t") and k + 1 < len(sys.argv):
            return os.path.join(sys.argv[k + 1], "cython")
    return os.path.join("build", "cython")


setup(
    packages=["sph"],
    ext_modules=cythonize([extension()], build_dir=cython_folder(),
                          compiler_directives={"language_level": 3}),
    cmdclass={"build_ext": BuildExtForcedOnOptChange},
)
