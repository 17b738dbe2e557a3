"""Parameter files: `Key value` per line, `%` or `#` starts a comment.

One table of keys (GADGET-2 style strictness): a missing key, an unknown key, a key
given twice or a value of the wrong type is an error naming the file, the line and
the key.  Keys that belong to an OPT flag are required in builds with that flag and
rejected, with the flag named, in builds without it; a key that a flag makes
meaningless (ArtBulkViscConst with GSPH) is rejected in builds with that flag.  A few
keys are optional and default to the course's values: the shock tube states and the
Sedov blast energy (for stress tests); they too belong to their scene's flag.  One
optional key is left out when it is missing (default ABSENT), so that the runs of the
slides echo exactly the parameters they always did: RampWidth, which selects McNally
et al.'s smooth Kelvin-Helmholtz state.
"""
from collections import namedtuple

Key = namedtuple("Key", "name kind option check help default not_with",
                 defaults=(None, None))
# why a key does not apply to a build with the flag of its `not_with`
NOT_WITH_REASON = {"GSPH": "Godunov SPH has no artificial viscosity"}


def _within(lo, hi, open_lo=False):
    """(check, rule) for lo <= v <= hi (lo < v with open_lo).  The bounds mark where a
    value stops being a choice anyone makes and becomes a typo (docs/options.md, "Parameter
    files"); values inside them that a run cannot survive are stopped by its checks."""
    if open_lo:
        return (lambda v: lo < v <= hi, f"must be in ({lo:g}, {hi:g}]")
    return (lambda v: lo <= v <= hi, f"must be in [{lo:g}, {hi:g}]")


_any = (lambda v: True, "")
_STATE = _within(1e-12, 1e12)  # densities, pressures, energies: far from overflow in
                               # any product the run forms of them
# a key's option: one flag, or a tuple of flags any of which takes the key
VARIABLE_ALPHA = ("REDUCEVISC", "CULLEN_DEHNEN")
ABSENT = "absent"  # default of an optional key that stays out of the values when missing

KEYS = (
    Key("OutputFileBase", str, None, _any, "base name of the output files"),
    # the upper bound per dimension is checked in _check_consistency
    Key("Ngrid", int, None, (lambda v: v >= 2, "must be >= 2"),
        "particles per unit length (in the denser state)"),
    # 1666 (for 1.666) is accepted: the run stops at step 0 on its overflow check
    Key("Gamma", float, None, _within(1.0, 1e4, open_lo=True), "adiabatic index"),
    Key("ArtBulkViscConst", float, None, _within(0.0, 10.0), "artificial viscosity alpha",
        not_with="GSPH"),
    # the leapfrog is unstable well below 2; the stress matrix runs 1.0, 1.5 and 2.0
    Key("CourantFac", float, None, _within(0.0, 2.0, open_lo=True),
        "Courant factor of the time step"),
    Key("BegTime", float, None, _within(-1e10, 1e10), "start time"),
    Key("MaxTime", float, None, _within(-1e10, 1e10), "end time"),
    Key("DtOutput", float, None, _within(0.0, 1e10, open_lo=True),
        "interval between snapshots"),
    # the lower bound (the particle's own weight) and the upper one per dimension are
    # checked in _check_consistency
    Key("Nngb", float, None, (lambda v: v > 1, "must be > 1"),
        "neighbours within h (a real number)"),
    # either alpha switch: Morris & Monaghan's or Cullen & Dehnen's
    Key("MinAlpha", float, VARIABLE_ALPHA, _within(0.0, 10.0), "lower bound of alpha"),
    Key("ViscDecayLength", float, VARIABLE_ALPHA, _within(0.0, 100.0, open_lo=True),
        "alpha decays to MinAlpha over this many h / c"),
    # Price (2008) uses 1; at 100 the run stops on its entropy check (stress matrix)
    Key("ArtBulkCondConst", float, "AC", _within(0.0, 100.0),
        "artificial conduction strength"),
    # optional, with the course's values as defaults: other states for stress tests
    Key("LeftDensity", float, "ONE_D_SHOCKTUBE", _STATE, "shock tube left rho", 1.0),
    Key("LeftPressure", float, "ONE_D_SHOCKTUBE", _STATE, "shock tube left P", 1.0),
    Key("RightDensity", float, "ONE_D_SHOCKTUBE", _STATE, "shock tube right rho", 0.25),
    Key("RightPressure", float, "ONE_D_SHOCKTUBE", _STATE, "shock tube right P", 0.1),
    Key("BlastEnergy", float, "THREE_D_SEDOV", _STATE, "Sedov blast energy E", 1.0),
    # the ramps of the four quarters must fit in them: Delta = 0.025 (McNally et al.)
    Key("RampWidth", float, "TWO_D_KH", _within(0.0, 0.25), "KH: width Delta of McNally "
        "et al. (2012)'s smooth ramps, their state (0 or absent: the slides' sharp one)",
        ABSENT),
)
KEYS_BY_NAME = {key.name: key for key in KEYS}


def has_option(key, options):
    """Whether the build has the key's option (one of them, for a tuple)."""
    flags = key.option if isinstance(key.option, tuple) else (key.option,)
    return any(flag in options for flag in flags)


def option_text(key):
    """The key's option as the messages name it: -DAC, or -DREDUCEVISC or -DCULLEN_DEHNEN."""
    flags = key.option if isinstance(key.option, tuple) else (key.option,)
    return " or ".join("-D" + flag for flag in flags)


def applies(key, options):
    """Whether a build with the OPT names `options` takes the key."""
    return (key.option is None or has_option(key, options)) and key.not_with not in options


class ParamError(ValueError):
    """A parameter file that cannot be used with this build."""


def _convert(text, kind):
    if kind is str:
        return text
    if kind is int:
        return int(text, 10)
    value = float(text)
    if value != value or value in (float("inf"), float("-inf")):
        raise ValueError(text)
    return value


def _parse_lines(path, text):
    """Yield (line number, key, value text) for each non-empty line."""
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw
        for mark in "%#":
            line = line.split(mark, 1)[0]
        words = line.split()
        if not words:
            continue
        if len(words) != 2:
            raise ParamError(f"{path}, line {number}: expected 'Key value', got "
                             f"'{raw.strip()}'")
        yield number, words[0], words[1]


def write_params(path, values):
    """Write a parameter file, one `Key value` line per entry in order: the format
    read_params reads."""
    with open(path, "w") as f:
        for key, value in values.items():
            f.write(f"{key} {value}\n")
    return path


def read_params(path, options):
    """Read the parameter file `path` for a build with the given OPT `options` (a set of
    names such as {"ONE_D_SHOCKTUBE", "REDUCEVISC"}); return a dict key -> value in the
    table's order."""
    try:
        with open(path) as f:
            text = f.read()
    except FileNotFoundError:
        raise ParamError(f"parameter file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ParamError(f"parameter file {path} cannot be read: {err}") from None

    values, where = {}, {}
    for number, name, text_value in _parse_lines(path, text):
        here = f"{path}, line {number}"
        key = KEYS_BY_NAME.get(name)
        if key is None:
            raise ParamError(f"{here}: unknown key '{name}'; the keys are "
                             + ", ".join(KEYS_BY_NAME))
        if name in values:
            raise ParamError(f"{here}: key '{name}' given twice (first on line {where[name]})")
        if key.option and not has_option(key, options):
            lines = " or ".join(f"'OPT += {flag}'" for flag in option_text(key).split(" or "))
            raise ParamError(f"{here}: key '{name}' needs a build with {option_text(key)}: "
                             f"uncomment {lines} in the Makefile and run "
                             "make, or remove the line")
        if key.not_with in options:
            raise ParamError(f"{here}: key '{name}' does not apply to a -D{key.not_with} "
                             f"build ({NOT_WITH_REASON[key.not_with]}): remove the line, "
                             f"or comment out 'OPT += -D{key.not_with}' in the Makefile "
                             "and run make")
        try:
            value = _convert(text_value, key.kind)
        except ValueError:
            raise ParamError(f"{here}: key '{name}' needs a{'n' if key.kind is int else ''} "
                             f"{key.kind.__name__} value, got '{text_value}'") from None
        valid, rule = key.check
        if not valid(value):
            raise ParamError(f"{here}: key '{name}' {rule}, got {text_value}")
        values[name], where[name] = value, number

    for key in KEYS:
        if key.name in values or key.default is ABSENT:
            continue
        if key.default is not None and has_option(key, options):
            values[key.name] = key.default
        if key.name not in values and applies(key, options):
            extra = f" (a {option_text(key)} build needs it)" if key.option else ""
            raise ParamError(f"{path}: key '{key.name}' is missing{extra}: add a line "
                             f"'{key.name} <value>' ({key.help})")
    _check_consistency(path, values, where, options)
    return {key.name: values[key.name] for key in KEYS if key.name in values}


# alpha_D sigma_D w(0): the particle's own share of alpha_D h^D rho = m Nngb; a smaller
# Nngb has no solution h (the constraint is already exceeded at h -> 0); cubic spline
# and, with -DWENDLAND_C4 or -DWENDLAND_C6, the Wendland functions (csrc/kernel.h)
SELF_NEIGHBOURS = {"ONE_D_SHOCKTUBE": (1, 8.0 / 3.0), "TWO_D_KH": (2, 40.0 / 7.0),
                   "THREE_D_SEDOV": (3, 32.0 / 3.0)}
# Typos beyond doubt: twenty times the usual Nngb (5, 20, 48), and an Ngrid whose
# particle count (Ngrid^D, about 1e9) the core's int indices and any one machine's
# memory could not hold.
MOST_NEIGHBOURS = {1: 100, 2: 500, 3: 1000}
MOST_NGRID = {1: 10 ** 8, 2: 32768, 3: 1024}
SELF_NEIGHBOURS_WENDLAND_C4 = {"ONE_D_SHOCKTUBE": (1, 3.0), "TWO_D_KH": (2, 9.0),
                               "THREE_D_SEDOV": (3, 495.0 / 24.0)}
SELF_NEIGHBOURS_WENDLAND_C6 = {"ONE_D_SHOCKTUBE": (1, 55.0 / 16.0), "TWO_D_KH": (2, 78.0 / 7.0),
                               "THREE_D_SEDOV": (3, 1365.0 / 48.0)}
MAX_OUTPUTS = 100000


def _check_consistency(path, values, where, options):
    if values["MaxTime"] <= values["BegTime"]:
        raise ParamError(f"{path}, line {where['MaxTime']}: MaxTime must be larger than "
                         "BegTime")
    outputs = (values["MaxTime"] - values["BegTime"]) / values["DtOutput"]
    if outputs > MAX_OUTPUTS:
        raise ParamError(f"{path}, line {where['DtOutput']}: DtOutput {values['DtOutput']:g} "
                         f"asks for {outputs:.3g} snapshots between BegTime and MaxTime "
                         f"(at most {MAX_OUTPUTS}): raise DtOutput")
    table = (SELF_NEIGHBOURS_WENDLAND_C4 if "WENDLAND_C4" in options else
             SELF_NEIGHBOURS_WENDLAND_C6 if "WENDLAND_C6" in options else SELF_NEIGHBOURS)
    for scene, (dim, least) in table.items():
        if scene not in options:
            continue
        if values["Nngb"] <= least:
            raise ParamError(f"{path}, line {where['Nngb']}: Nngb {values['Nngb']:g} is too "
                             f"small in {dim}-D: a particle's own kernel weight already "
                             f"counts as {least:.3g} neighbours; use Nngb > {least:.3g} "
                             f"(typical: {(5, 20, 48)[dim - 1]})")
        if values["Nngb"] > MOST_NEIGHBOURS[dim]:
            raise ParamError(f"{path}, line {where['Nngb']}: Nngb {values['Nngb']:g} is more "
                             f"than {MOST_NEIGHBOURS[dim]}, the most a {dim}-D run here takes "
                             f"(typical: {(5, 20, 48)[dim - 1]})")
        if values["Ngrid"] > MOST_NGRID[dim]:
            raise ParamError(f"{path}, line {where['Ngrid']}: Ngrid {values['Ngrid']} would "
                             f"make about {values['Ngrid']:.3g}^{dim} particles, more than a "
                             f"run here can hold: use Ngrid <= {MOST_NGRID[dim]}")
    if "MinAlpha" in values and values["MinAlpha"] > values["ArtBulkViscConst"]:
        raise ParamError(f"{path}, line {where['MinAlpha']}: MinAlpha must not exceed "
                         "ArtBulkViscConst (the largest alpha)")
