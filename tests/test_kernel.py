"""The cubic spline kernel of the C core (csrc/kernel.h), through each dimension's build.

W = sigma/h^D {1 - 6u^2 + 6u^3 (u <= 1/2); 2(1-u)^3 (1/2 <= u <= 1); 0}, u = r/h,
sigma = 4/3, 40/(7 pi), 8/pi for D = 1, 2, 3 (DESIGN.md "Method").
"""
import numpy as np
import pytest

BUILDS = {1: "-DONE_D_SHOCKTUBE -DOMP=2", 2: "-DTWO_D_KH -DOMP=2", 3: "-DTHREE_D_SEDOV -DOMP=2"}
SIGMA = {1: 4.0 / 3.0, 2: 40.0 / (7.0 * np.pi), 3: 8.0 / np.pi}
H_VALUES = (0.013, 1.0, 3.7)  # small, unit and large support radii


def measure(dim, r):
    """Surface of the sphere of radius r in D dimensions: 2, 2 pi r, 4 pi r^2."""
    return {1: 2.0 * np.ones_like(r), 2: 2.0 * np.pi * r, 3: 4.0 * np.pi * r * r}[dim]


def reference_w(u):
    """The DESIGN.md formula, written independently of the C code."""
    return np.where(u <= 0.5, 1 - 6 * u**2 + 6 * u**3,
                    np.where(u <= 1.0, 2 * (1 - u) ** 3, 0.0))


@pytest.fixture(scope="module", params=[1, 2, 3], ids=["1d", "2d", "3d"])
def kernel(request, build):
    module = build(BUILDS[request.param]).module()
    assert module.DIMENSION == request.param
    return request.param, module.kernel


def test_kernel_matches_formula(kernel):
    dim, w = kernel
    for h in H_VALUES:
        u = np.linspace(0.0, 1.2, 1201)
        wk, _ = w(u * h, h)
        expected = SIGMA[dim] / h**dim * reference_w(u)
        # same polynomial evaluated in another order: a few ulps of W(0) = sigma/h^D
        assert np.max(np.abs(wk - expected)) <= 1e-14 * SIGMA[dim] / h**dim


def test_normalisation(kernel):
    dim, w = kernel
    nodes, weights = np.polynomial.legendre.leggauss(5)
    for h in H_VALUES:
        total = 0.0
        for a, b in ((0.0, 0.5 * h), (0.5 * h, h)):  # the two polynomial pieces
            r = 0.5 * (b - a) * nodes + 0.5 * (a + b)
            wk, _ = w(np.ascontiguousarray(r), h)
            total += 0.5 * (b - a) * np.sum(weights * wk * measure(dim, r))
        # 5-point Gauss-Legendre is exact for degree <= 9 (W r^2 has degree 5 per
        # piece), so only round-off of ~10 terms remains
        assert abs(total - 1.0) <= 1e-13, (dim, h, total)


def test_derivative_matches_finite_differences(kernel):
    dim, w = kernel
    for h in H_VALUES:
        r = np.linspace(0.0, 1.1, 2201)[1:] * h
        delta = 1e-5 * h
        _, dwk = w(r, h)
        wp, _ = w(r + delta, h)
        wm, _ = w(np.abs(r - delta), h)  # W is even in r: |r - delta| near r = 0
        fd = (wp - wm) / (2 * delta)
        scale = 2.0 * SIGMA[dim] / h ** (dim + 1)  # max |dW/dr|, at u = 1/3
        # truncation delta^2 |W'''|/6 <= 3e-10 scale, round-off eps W(0)/delta ~ 1e-11
        # scale; W'' is continuous at u = 1/2 and u = 1, so no point needs excluding
        assert np.max(np.abs(dwk - fd)) <= 1e-8 * scale, (dim, h)
        assert np.all(dwk <= 0.0)  # W decreases monotonically out to the support


def test_compact_support_and_continuity(kernel):
    dim, w = kernel
    for h in H_VALUES:
        norm = SIGMA[dim] / h**dim
        # u = r * (1/h) is rounded, so a point at r = h may see u one ulp below 1
        # (then 2(1-u)^3 ~ 1e-47); a few ulps further out u >= 1 for sure
        beyond = np.array([h * (1 + 1e-15), 1.5 * h, 10 * h])
        wk, dwk = w(beyond, h)
        assert np.all(wk == 0.0) and np.all(dwk == 0.0)  # exactly zero beyond u = 1
        edge = np.array([np.nextafter(h, 0.0), h])
        wk, dwk = w(edge, h)
        # 2 (1-u)^3 and -6 (1-u)^2 with 1-u of a few ulps: W goes continuously to zero
        assert np.all(0.0 <= wk) and np.all(wk <= 1e-40 * norm)
        assert np.all(np.abs(dwk) <= 1e-28 * norm / h)
        half = 0.5 * h
        around = np.array([np.nextafter(half, 0.0), half, np.nextafter(half, h)])
        wk, dwk = w(around, h)
        # both pieces give 1/4 at u = 1/2; one ulp in u moves W by ~1.5 ulp only
        assert np.max(np.abs(wk - 0.25 * norm)) <= 1e-14 * norm
        # dW/dr = -1.5 sigma/h^(D+1) from both sides
        assert np.max(np.abs(dwk + 1.5 * norm / h)) <= 1e-14 * norm / h


def test_central_value(kernel):
    dim, w = kernel
    for h in H_VALUES:
        wk, dwk = w(np.array([0.0]), h)
        # sigma/h^D: h^D is h*h*h in C and pow() here, a few ulps apart at most
        assert wk[0] == pytest.approx(SIGMA[dim] / h**dim, rel=1e-15)
        assert dwk[0] == 0.0  # the kernel is flat at the centre


# ---- -DWENDLAND_C4, -DWENDLAND_C6: the Wendland functions (Dehnen & Aly 2012, table 1) ----

WENDLAND_SIGMA = {"WENDLAND_C4": {1: 1.5, 2: 9.0 / np.pi, 3: 495.0 / (32.0 * np.pi)},
                  "WENDLAND_C6": {1: 55.0 / 32.0, 2: 78.0 / (7.0 * np.pi),
                                  3: 1365.0 / (64.0 * np.pi)}}


def reference_wendland(flag, dim, u):
    """Dehnen & Aly's table 1, written independently of the C code."""
    a = np.clip(1.0 - u, 0.0, None)
    if flag == "WENDLAND_C4":
        if dim == 1:
            return a ** 5 * (1 + 5 * u + 8 * u ** 2)
        return a ** 6 * (1 + 6 * u + 35.0 / 3.0 * u ** 2)
    if dim == 1:
        return a ** 7 * (1 + 7 * u + 19 * u ** 2 + 21 * u ** 3)
    return a ** 8 * (1 + 8 * u + 25 * u ** 2 + 32 * u ** 3)


@pytest.fixture(scope="module", params=[(f, d) for f in WENDLAND_SIGMA for d in (1, 2, 3)],
                ids=lambda p: f"{p[0][-2:]}-{p[1]}d")
def wendland(request, build):
    flag, dim = request.param
    opt = BUILDS[dim].replace(" -DOMP", f" -D{flag} -DOMP")
    module = build(opt).module()
    assert flag in module.OPTIONS.split()
    return flag, dim, module.kernel


def test_wendland_formula_normalisation_and_derivative(wendland):
    """W matches the table to a few ulps of W(0); integrates to 1 (8-point
    Gauss-Legendre is exact to degree 15: W r^2 has degree 10 for C4, 13 for C6); dW/dr
    matches central differences (truncation delta^2 |W'''| / 6 ~ 1e-9 of max |W'|);
    W(0) = sigma/h^D, W'(0) = 0, and W, W' vanish exactly from u = 1 on."""
    flag, dim, w = wendland
    sigma = WENDLAND_SIGMA[flag][dim]
    nodes, weights = np.polynomial.legendre.leggauss(8)
    for h in H_VALUES:
        u = np.linspace(0.0, 1.2, 1201)
        wk, _ = w(u * h, h)
        assert np.max(np.abs(wk - sigma / h ** dim * reference_wendland(flag, dim, u))) \
            <= 1e-14 * sigma / h ** dim
        r = np.ascontiguousarray(0.5 * h * (nodes + 1.0))
        total = 0.5 * h * np.sum(weights * w(r, h)[0] * measure(dim, r))
        assert abs(total - 1.0) <= 1e-13, (dim, h, total)
        r = np.linspace(0.0, 1.1, 2201)[1:] * h
        delta = 1e-5 * h
        fd = (w(r + delta, h)[0] - w(np.abs(r - delta), h)[0]) / (2 * delta)
        dwk = w(r, h)[1]
        scale = np.max(np.abs(dwk))
        assert np.max(np.abs(dwk - fd)) <= 1e-8 * scale, (dim, h)
        assert np.all(dwk <= 0.0)
        wk, dwk = w(np.array([0.0, h, 1.5 * h]), h)
        assert wk[0] == pytest.approx(sigma / h ** dim, rel=1e-15) and dwk[0] == 0.0
        assert np.all(wk[1:] == 0.0) and np.all(dwk[1:] == 0.0)
