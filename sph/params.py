"""Parameter files: `Key value` per line, `%` or `#` starts a comment.

One table of keys (GADGET-2 style strictness): a missing key, an unknown key, a key
given twice or a value of the wrong type is an error naming the file, the line and
the key.  Keys that belong to an OPT flag are required in builds with that flag and
rejected, with the flag named, in builds without it; a key that a flag makes
meaningless (ArtBulkViscConst with GSPH) is rejected in builds with that flag.  A few
keys are optional and default to the course's values: the shock tube states and the
Sedov blast energy (for stress tests); they too belong to their scene's flag.
"""
from collections import namedtuple

Key = namedtuple("Key", "name kind option check help default not_with",
                 defaults=(None, None))
# why a key does not apply to a build with the flag of its `not_with`
NOT_WITH_REASON = {"GSPH": "Godunov SPH has no artificial viscosity"}

_positive = (lambda v: v > 0, "must be > 0")
_nonnegative = (lambda v: v >= 0, "must be >= 0")
_any = (lambda v: True, "")

KEYS = (
    Key("OutputFileBase", str, None, _any, "base name of the output files"),
    Key("Ngrid", int, None, (lambda v: v >= 2, "must be >= 2"),
        "particles per unit length (in the denser state)"),
    Key("Gamma", float, None, (lambda v: v > 1, "must be > 1"), "adiabatic index"),
    Key("ArtBulkViscConst", float, None, _nonnegative, "artificial viscosity alpha",
        not_with="GSPH"),
    Key("CourantFac", float, None, _positive, "Courant factor of the time step"),
    Key("BegTime", float, None, _any, "start time"),
    Key("MaxTime", float, None, _any, "end time"),
    Key("DtOutput", float, None, _positive, "interval between snapshots"),
    Key("Nngb", float, None, (lambda v: v > 1, "must be > 1"),
        "neighbours within h (a real number)"),
    Key("MinAlpha", float, "REDUCEVISC", _nonnegative, "lower bound of alpha"),
    Key("ViscDecayLength", float, "REDUCEVISC", _positive,
        "alpha decays to MinAlpha over this many h / c"),
    Key("ArtBulkCondConst", float, "AC", _nonnegative, "artificial conduction strength"),
    # optional, with the course's values as defaults: other states for stress tests
    Key("LeftDensity", float, "ONE_D_SHOCKTUBE", _positive, "shock tube left rho", 1.0),
    Key("LeftPressure", float, "ONE_D_SHOCKTUBE", _positive, "shock tube left P", 1.0),
    Key("RightDensity", float, "ONE_D_SHOCKTUBE", _positive, "shock tube right rho", 0.25),
    Key("RightPressure", float, "ONE_D_SHOCKTUBE", _positive, "shock tube right P", 0.1),
    Key("BlastEnergy", float, "THREE_D_SEDOV", _positive, "Sedov blast energy E", 1.0),
)
KEYS_BY_NAME = {key.name: key for key in KEYS}


def applies(key, options):
    """Whether a build with the OPT names `options` takes the key."""
    return (key.option is None or key.option in options) and key.not_with not in options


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
        if key.option and key.option not in options:
            raise ParamError(f"{here}: key '{name}' needs a build with -D{key.option}: "
                             f"uncomment 'OPT += -D{key.option}' in the Makefile and run "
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
        if key.name not in values and key.default is not None and key.option in options:
            values[key.name] = key.default
        if key.name not in values and applies(key, options):
            extra = f" (a -D{key.option} build needs it)" if key.option else ""
            raise ParamError(f"{path}: key '{key.name}' is missing{extra}: add a line "
                             f"'{key.name} <value>' ({key.help})")
    _check_consistency(path, values, where, options)
    return {key.name: values[key.name] for key in KEYS if key.name in values}


# alpha_D sigma_D w(0): the particle's own share of alpha_D h^D rho = m Nngb; a smaller
# Nngb has no solution h (the constraint is already exceeded at h -> 0)
SELF_NEIGHBOURS = {"ONE_D_SHOCKTUBE": (1, 8.0 / 3.0), "TWO_D_KH": (2, 40.0 / 7.0),
                   "THREE_D_SEDOV": (3, 32.0 / 3.0)}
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
    for scene, (dim, least) in SELF_NEIGHBOURS.items():
        if scene in options and values["Nngb"] <= least:
            raise ParamError(f"{path}, line {where['Nngb']}: Nngb {values['Nngb']:g} is too "
                             f"small in {dim}-D: a particle's own kernel weight already "
                             f"counts as {least:.3g} neighbours; use Nngb > {least:.3g} "
                             f"(typical: {(5, 20, 48)[dim - 1]})")
    if "MinAlpha" in values and values["MinAlpha"] > values["ArtBulkViscConst"]:
        raise ParamError(f"{path}, line {where['MinAlpha']}: MinAlpha must not exceed "
                         "ArtBulkViscConst (the largest alpha)")
