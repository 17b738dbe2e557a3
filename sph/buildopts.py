"""The OPT flags of the Makefile: parse and check them before anything is compiled.

Used by setup.py (so a bad flag stops the build with a message naming it) and by the
tests; imports nothing compiled.
"""
import math
import re

SCENES = ("ONE_D_SHOCKTUBE", "TWO_D_KH", "THREE_D_SEDOV")
SWITCHES = ("REDUCEVISC", "CULLEN_DEHNEN", "AC", "GSPH", "GSPH_ANRS", "WENDLAND_C4",
            "WENDLAND_C6", "INDIVIDUAL_TIMESTEPS", "REFRESH_SLEEPERS", "IAD")
# GSPH (Godunov SPH) has no artificial viscosity or conduction for these to tune, and
# gradients of its own in place of IAD's
NOT_WITH_GSPH = ("REDUCEVISC", "AC", "IAD")
VALUED = {"PERIODIC": "a positive box size, e.g. -DPERIODIC=1.0",
          "OMP": "a positive number of threads, e.g. -DOMP=2"}
SYSTYPES = ("with_omp", "without_omp")

ALLOWED = ("allowed flags: -DONE_D_SHOCKTUBE, -DTWO_D_KH, -DTHREE_D_SEDOV (exactly one), "
           "-DREDUCEVISC, -DCULLEN_DEHNEN (not with -DREDUCEVISC or -DGSPH), -DAC, -DGSPH (not "
           "with -DREDUCEVISC, -DAC or -DIAD), -DGSPH_ANRS (with "
           "-DGSPH), -DWENDLAND_C4 or -DWENDLAND_C6, -DINDIVIDUAL_TIMESTEPS, -DREFRESH_SLEEPERS (with "
           "-DINDIVIDUAL_TIMESTEPS), -DIAD (not with -DGSPH), -DPERIODIC=<box size>, -DOMP=<threads>")


class OptError(ValueError):
    """An OPT flag or SYSTYPE that cannot be built."""


# Spelled so that C reads them as Python does: no octal 010, no 1_000, no inf.
_POSITIVE_INTEGER = r"[1-9][0-9]*"
_DECIMAL = r"(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"


def _positive(name, value, kind):
    pattern = _POSITIVE_INTEGER if kind is int else _DECIMAL
    ok = re.fullmatch(pattern, value) is not None
    if ok and kind is float:
        ok = math.isfinite(float(value)) and float(value) > 0
    if not ok:
        raise OptError(f"OPT flag -D{name}={value}: the value must be {VALUED[name]}")
    return value


def parse_opt(opt):
    """Parse an OPT string like '-DONE_D_SHOCKTUBE -DOMP=2' into a dict name -> value
    (None for plain switches); raise OptError naming the bad flag."""
    flags = {}
    for token in opt.split():
        if not token.startswith("-D") or len(token) == 2:
            raise OptError(f"OPT entry '{token}' is not of the form -DNAME or -DNAME=VALUE; "
                           + ALLOWED)
        name, eq, value = token[2:].partition("=")
        if name in flags:
            raise OptError(f"OPT flag -D{name} is given twice")
        if name in SCENES or name in SWITCHES:
            if eq:
                raise OptError(f"OPT flag -D{name} takes no value (got '{token}')")
            flags[name] = None
        elif name in VALUED:
            if not eq or not value:
                raise OptError(f"OPT flag -D{name} needs a value: {VALUED[name]}")
            flags[name] = _positive(name, value, float if name == "PERIODIC" else int)
        else:
            raise OptError(f"unknown OPT flag '{token}'; " + ALLOWED)
    scenes = [s for s in SCENES if s in flags]
    if len(scenes) != 1:
        which = "none" if not scenes else " and ".join("-D" + s for s in scenes)
        raise OptError(f"OPT must switch on exactly one scene flag (found {which}): "
                       "uncomment one of -DONE_D_SHOCKTUBE, -DTWO_D_KH, -DTHREE_D_SEDOV "
                       "in the Makefile")
    clash = [name for name in NOT_WITH_GSPH if "GSPH" in flags and name in flags]
    if clash:
        why = []
        if set(clash) - {"IAD"}:
            why.append("Godunov SPH has no artificial viscosity or conduction to tune")
        if "IAD" in clash:
            why.append("Godunov SPH has gradients of its own, which IAD's linear-exact "
                       "gradients of standard SPH's force do not replace")
        raise OptError(f"OPT flag -DGSPH does not combine with "
                       f"{' and '.join('-D' + name for name in clash)}: {'; '.join(why)}; "
                       "in the Makefile comment "
                       "out 'OPT += -DGSPH' or "
                       + " and ".join(f"'OPT += -D{name}'" for name in clash))
    if "CULLEN_DEHNEN" in flags:
        # a switch for the viscosity's alpha: REDUCEVISC is another, GSPH has no viscosity
        for other, why in (("REDUCEVISC", "both set the viscosity's alpha, Cullen & Dehnen's "
                            "switch replaces Morris & Monaghan's"),
                           ("GSPH", "Godunov SPH has no artificial viscosity to switch")):
            if other in flags:
                raise OptError(f"OPT flag -DCULLEN_DEHNEN does not combine with -D{other}: "
                               f"{why}; in the Makefile comment out 'OPT += -D{other}' or "
                               "'OPT += -DCULLEN_DEHNEN'")
    if "GSPH_ANRS" in flags and "GSPH" not in flags:
        raise OptError("OPT flag -DGSPH_ANRS chooses the pair Riemann solver of Godunov "
                       "SPH and needs -DGSPH: in the Makefile uncomment 'OPT += -DGSPH' or "
                       "comment out 'OPT += -DGSPH_ANRS'")
    if "WENDLAND_C4" in flags and "WENDLAND_C6" in flags:
        raise OptError("OPT flags -DWENDLAND_C4 and -DWENDLAND_C6 each choose the kernel: "
                       "in the Makefile comment out one of 'OPT += -DWENDLAND_C4' and "
                       "'OPT += -DWENDLAND_C6'")
    if "REFRESH_SLEEPERS" in flags and "INDIVIDUAL_TIMESTEPS" not in flags:
        # it refreshes the neighbours that sleep, which only individual steps have
        raise OptError("OPT flag -DREFRESH_SLEEPERS needs -DINDIVIDUAL_TIMESTEPS: it "
                       "refreshes the density of the sleeping neighbours of the active "
                       "particles, and with the global step no particle sleeps; in the "
                       "Makefile uncomment 'OPT += -DINDIVIDUAL_TIMESTEPS' or comment out "
                       "'OPT += -DREFRESH_SLEEPERS'")
    return flags


def parse_systype(systype):
    """'"with_omp"' (quotes and spaces as the Makefile leaves them) -> 'with_omp'."""
    value = systype.strip().strip('"').strip("'").strip()
    if value not in SYSTYPES:
        raise OptError(f"SYSTYPE '{value}' is unknown: use SYSTYPE = \"with_omp\" or "
                       "SYSTYPE = \"without_omp\"")
    return value
