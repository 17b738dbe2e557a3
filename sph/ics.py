"""Initial conditions of the three scenes (DESIGN.md "Scenes"), as plain arrays.

Each function returns a dict with pos (N, D), vel (N, D), mass (N), a first guess of
h (N) from the nominal density (alpha_D h^D rho = m Nngb), and either u (N) or P (N).
The entropy is set by the core from that and the SPH density of the lattice: from u
as GADGET-2 does (shock tube, Sedov: the energy is what is given), or from P for
pressure equilibrium (Kelvin-Helmholtz: a uniform P = 2.5 across the interfaces,
where u from the nominal densities would start with a pressure jump of ~15%).
"""
import numpy as np

VOLUME_FACTOR = {1: 2.0, 2: np.pi, 3: 4.0 * np.pi / 3.0}  # alpha_D


class ICError(ValueError):
    """Parameters from which the scene's initial conditions cannot be made."""

SHOCKTUBE_LEFT = dict(rho=1.0, P=1.0, v=0.0)
SHOCKTUBE_RIGHT = dict(rho=0.25, P=0.1, v=0.0)


def hsml_guess(mass, rho, nngb, dim):
    return (nngb * mass / (VOLUME_FACTOR[dim] * rho)) ** (1.0 / dim)


def lattice_1d(lo, hi, spacing):
    """Cell-centred points of the given spacing filling [lo, hi)."""
    n = int(round((hi - lo) / spacing))
    return lo + (np.arange(n) + 0.5) * spacing


def shocktube(params):
    """Sod-like tube on x in [-0.5, 0.5], interface at x = 0, equal-mass particles.

    Ngrid is the number of particles per unit length in the left state; the right state
    is spaced by m / rho_R so that the masses are equal (Ngrid a multiple of 8 makes
    both halves exact lattices, which a periodic box needs).  The optional keys
    LeftDensity, LeftPressure, RightDensity, RightPressure change the states."""
    gamma, ngrid = params["Gamma"], params["Ngrid"]
    left = dict(SHOCKTUBE_LEFT, rho=params.get("LeftDensity", SHOCKTUBE_LEFT["rho"]),
                P=params.get("LeftPressure", SHOCKTUBE_LEFT["P"]))
    right = dict(SHOCKTUBE_RIGHT, rho=params.get("RightDensity", SHOCKTUBE_RIGHT["rho"]),
                 P=params.get("RightPressure", SHOCKTUBE_RIGHT["P"]))
    mass = left["rho"] / ngrid
    if mass / right["rho"] > 0.5:
        raise ICError(f"the right state (RightDensity {right['rho']:g}) gets particles "
                      f"{mass / right['rho']:g} apart, so none in its half of the tube: "
                      f"raise Ngrid to at least {2 * left['rho'] / right['rho']:g}")
    x = np.concatenate([lattice_1d(-0.5, 0.0, mass / left["rho"]),
                        lattice_1d(0.0, 0.5, mass / right["rho"])])
    is_left = x < 0.0
    rho = np.where(is_left, left["rho"], right["rho"])
    pres = np.where(is_left, left["P"], right["P"])
    vel = np.where(is_left, left["v"], right["v"])
    n = len(x)
    return dict(pos=x.reshape(n, 1), vel=vel.reshape(n, 1), mass=np.full(n, mass),
                u=pres / ((gamma - 1.0) * rho),
                h=hsml_guess(mass, rho, params["Nngb"], 1))


KH_DENSE = dict(rho=2.0, vx=0.5)    # the band |y - 0.5| < 0.25
KH_LIGHT = dict(rho=1.0, vx=-0.5)   # outside it
KH_PRESSURE = 2.5
KH_SEED = dict(amplitude=0.025, wavelength=0.5, width=0.05 / np.sqrt(2.0))


def lattice_2d(nx, ny, y_lo, y_hi):
    """nx x ny cell-centred lattice filling [0, 1) x [y_lo, y_hi)."""
    x = (np.arange(nx) + 0.5) / nx
    y = y_lo + (np.arange(ny) + 0.5) * (y_hi - y_lo) / ny
    xx, yy = np.meshgrid(x, y)
    return np.column_stack([xx.ravel(), yy.ravel()])


def light_lattice_shape(count, spacing):
    """(nx, ny) of the light medium's lattice over the unit width and height 1/2:
    nx * ny as close as possible to `count` (equal masses, density ratio kept), with
    cells no further from square than 4:5."""
    best = None
    for nx in range(max(1, int(0.7 / spacing)), int(1.6 / spacing) + 2):
        ny = max(1, int(round(count / nx)))
        aspect = (0.5 / ny) * nx
        if 0.8 <= aspect <= 1.25:
            score = (abs(nx * ny - count), abs(np.log(aspect)))
            if best is None or score < best[0]:
                best = (score, nx, ny)
    return best[1], best[2]


def kelvin_helmholtz(params):
    """The KH scene: McNally et al.'s smooth state when the parameter file gives a
    RampWidth > 0, else the slides' two sharp layers (sharp_kelvin_helmholtz)."""
    if params.get("RampWidth", 0.0) > 0.0:
        return mcnally_kelvin_helmholtz(params)
    return sharp_kelvin_helmholtz(params)


def sharp_kelvin_helmholtz(params):
    """Two shearing layers in the periodic unit box (Price 2008; McNally et al. 2012 seed).

    Ngrid is particles per unit length in the dense band (an Ngrid x Ngrid/2 lattice);
    the light medium is a lattice of the same particle mass with close to square cells,
    its rows split evenly between y in [0, 1/4) and [3/4, 1) so that it tiles the box
    across the periodic edge y = 0.  vy is seeded with wavelength 1/2, localised at
    the interfaces y = 1/4 and 3/4 by Gaussians of width KH_SEED["width"].  P is given
    (uniform), so that the entropy makes P = 2.5 with the SPH density exactly."""
    ngrid = params["Ngrid"]
    if ngrid % 2:
        raise ICError(f"Ngrid {ngrid} is odd: the KH scene needs an even Ngrid (Ngrid/2 "
                      "rows in the dense band)")
    dense = lattice_2d(ngrid, ngrid // 2, 0.25, 0.75)
    mass = KH_DENSE["rho"] / ngrid ** 2
    nx, ny = light_lattice_shape(0.5 * KH_LIGHT["rho"] / mass, np.sqrt(mass / KH_LIGHT["rho"]))
    light = lattice_2d(nx, ny, -0.25, 0.25)
    light[:, 1] %= 1.0
    pos = np.concatenate([dense, light])
    in_band = np.abs(pos[:, 1] - 0.5) < 0.25
    rho = np.where(in_band, KH_DENSE["rho"], KH_LIGHT["rho"])
    vel = np.zeros_like(pos)
    vel[:, 0] = np.where(in_band, KH_DENSE["vx"], KH_LIGHT["vx"])
    vel[:, 1] = kh_seed(pos[:, 0], pos[:, 1])
    n = len(pos)
    return dict(pos=pos, vel=vel, mass=np.full(n, mass), P=np.full(n, KH_PRESSURE),
                h=hsml_guess(mass, rho, params["Nngb"], 2))


def kh_seed(x, y):
    s = KH_SEED
    envelope = (np.exp(-(y - 0.25) ** 2 / (2 * s["width"] ** 2))
                + np.exp(-(y - 0.75) ** 2 / (2 * s["width"] ** 2)))
    return s["amplitude"] * np.sin(2.0 * np.pi * x / s["wavelength"]) * envelope


# McNally, Lyra & Passy 2012 (ApJS 201, 18), section 3: smooth ramps of width Delta
# between rho1 (light, vx = U1) and rho2 (dense, vx = U2), vy = 0.01 sin(4 pi x)
MCNALLY = dict(rho1=1.0, rho2=2.0, u1=0.5, u2=-0.5, seed=0.01, wavelength=0.5,
               pressure=2.5)


def mcnally_profile(y, f1, f2, delta):
    """McNally's ramp of a field between f1 (outer) and f2 (middle), fm = (f1 - f2)/2:
    f1 - fm e^((y-1/4)/D) (y < 1/4), f2 + fm e^((1/4-y)/D) (< 1/2),
    f2 + fm e^((y-3/4)/D) (< 3/4), f1 - fm e^((3/4-y)/D) (< 1)."""
    y = np.mod(np.asarray(y, dtype=float), 1.0)
    fm = 0.5 * (f1 - f2)
    return np.select([y < 0.25, y < 0.5, y < 0.75],
                     [f1 - fm * np.exp((y - 0.25) / delta),
                      f2 + fm * np.exp((0.25 - y) / delta),
                      f2 + fm * np.exp((y - 0.75) / delta)],
                     f1 - fm * np.exp((0.75 - y) / delta))


def mcnally_column_mass(y, delta):
    """The mass per unit width below y in [0, 1], int_0^y rho dy', of McNally's
    density: the profile integrated piece by piece."""
    rho1, rho2 = MCNALLY["rho1"], MCNALLY["rho2"]
    rm = 0.5 * (rho1 - rho2)
    y = np.asarray(y, dtype=float)
    tail = np.exp(-0.25 / delta)

    def piece(k, z):  # mass of piece k from its start to z
        a = 0.25 * k
        if k == 0:
            return rho1 * (z - a) - rm * delta * (np.exp((z - 0.25) / delta) - tail)
        if k == 1:
            return rho2 * (z - a) - rm * delta * (np.exp((0.25 - z) / delta) - 1.0)
        if k == 2:
            return rho2 * (z - a) + rm * delta * (np.exp((z - 0.75) / delta) - tail)
        return rho1 * (z - a) + rm * delta * (np.exp((0.75 - z) / delta) - 1.0)

    total = np.zeros_like(y)
    below = 0.0
    for k in range(4):
        lo, hi = 0.25 * k, 0.25 * (k + 1)
        inside = (y >= lo) & ((y < hi) | (k == 3))
        total = np.where(inside, below + piece(k, np.clip(y, lo, hi)), total)
        below += piece(k, hi)
    return total


def mcnally_rows(ngrid, delta):
    """Row heights y_k and particles per row of the smooth state's lattice.

    Equal masses m = 2 / Ngrid^2 (as the sharp scene: Ngrid per unit length where
    rho = 2), nx = Ngrid 2^(-1/4) particles in every row (square cells at the geometric
    mean density sqrt(2); cells are sqrt(2) : 1 tall where rho = 1, 1 : sqrt(2)
    flat where rho = 2), and the rows stretched in y so that each holds the mass of its own
    strip: row k sits where the column mass is (k + 1/2) m nx."""
    mass = 2.0 / ngrid ** 2
    nx = int(round(ngrid * 2.0 ** -0.25))
    column = mcnally_column_mass(1.0, delta)
    ny = int(round(column / (mass * nx)))
    targets = (np.arange(ny) + 0.5) * column / ny
    lo, hi = np.zeros(ny), np.ones(ny)
    for _ in range(60):  # bisection of the monotone column mass, to round-off
        mid = 0.5 * (lo + hi)
        below = mcnally_column_mass(mid, delta) < targets
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi), nx, column / (nx * ny)


def mcnally_kelvin_helmholtz(params):
    """McNally et al. 2012's well-posed KH state: rho and vx follow the smooth ramps of
    width Delta = RampWidth (mcnally_profile), P = 2.5, vy = 0.01 sin(4 pi x) everywhere.

    Equal-mass particles on a lattice stretched in y (mcnally_rows): every row has the
    same nx and x positions, so the density varies only from row to row, smoothly, and
    no two lattices meet anywhere.  The particle mass is the column mass over the
    particle count, so the mean density is exactly McNally's."""
    delta, ngrid = params["RampWidth"], params["Ngrid"]
    rows, nx, mass = mcnally_rows(ngrid, delta)
    x = (np.arange(nx) + 0.5) / nx
    xx, yy = np.meshgrid(x, rows)
    pos = np.column_stack([xx.ravel(), yy.ravel()])
    mc = MCNALLY
    rho = mcnally_profile(pos[:, 1], mc["rho1"], mc["rho2"], delta)
    vel = np.zeros_like(pos)
    vel[:, 0] = mcnally_profile(pos[:, 1], mc["u1"], mc["u2"], delta)
    vel[:, 1] = mc["seed"] * np.sin(2.0 * np.pi * pos[:, 0] / mc["wavelength"])
    n = len(pos)
    return dict(pos=pos, vel=vel, mass=np.full(n, mass), P=np.full(n, mc["pressure"]),
                h=hsml_guess(mass, rho, params["Nngb"], 2))


SEDOV_ENERGY = 1.0
SEDOV_AMBIENT_PRESSURE = 1e-6  # "negligible": 1e-6 of the blast energy density scale


def cubic_spline_3d(r, h):
    u = r / h
    w = np.where(u < 0.5, 1 - 6 * u ** 2 + 6 * u ** 3, np.where(u < 1, 2 * (1 - u) ** 3, 0.0))
    return 8.0 / np.pi / h ** 3 * w


def sedov(params):
    """Point blast: Ngrid^3 cubic lattice of rho = 1 in [-0.5, 0.5]^3, pressure 1e-6.

    The energy E = 1 (or the optional key BlastEnergy) goes to the particles within one smoothing length h_0 of the
    centre, h_0 being the lattice's own (alpha_3 h_0^3 rho = m Nngb), in proportion to
    the kernel weight W(r_i, h_0): u_i = E W_i / (m sum_j W_j), so sum m u_i = E."""
    gamma, ngrid = params["Gamma"], params["Ngrid"]
    x = (np.arange(ngrid) + 0.5) / ngrid - 0.5
    xx, yy, zz = np.meshgrid(x, x, x, indexing="ij")
    pos = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])
    n = len(pos)
    mass = 1.0 / n
    h0 = hsml_guess(mass, 1.0, params["Nngb"], 3)
    weight = cubic_spline_3d(np.sqrt(np.sum(pos ** 2, axis=1)), h0)
    energy = params.get("BlastEnergy", SEDOV_ENERGY)
    u = SEDOV_AMBIENT_PRESSURE / (gamma - 1.0) + energy * weight / (mass * weight.sum())
    return dict(pos=pos, vel=np.zeros_like(pos), mass=np.full(n, mass), u=u,
                h=np.full(n, h0))


SCENES = {"ONE_D_SHOCKTUBE": shocktube, "TWO_D_KH": kelvin_helmholtz,
          "THREE_D_SEDOV": sedov}
