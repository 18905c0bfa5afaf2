"""The multilinear weather kernel (mh370nlp.core.multilinear) in NumPy and CasADi, and its partial evaluation.

Independent references: scipy's ``RegularGridInterpolator`` and ``xarray.Dataset.interp`` for values; CasADi's
own ``ca.interpolant(..., "linear")`` (built here, clamped as the grid clamps) and central finite differences
for first derivatives.
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np
import pytest
import xarray as xr
from scipy.interpolate import RegularGridInterpolator

from mh370nlp.core.multilinear import MultilinearKernel
from mh370nlp.weather import WeatherGrid, open_weather

VALUE_TOL = 1e-10
JAC_TOL = 1e-8


@pytest.fixture(scope="module")
def grid(weather_nc) -> WeatherGrid:
    return open_weather(weather_nc)


@pytest.fixture(scope="module")
def fast(grid) -> ca.Function:
    return grid.casadi_function()


@pytest.fixture(scope="module")
def base(grid) -> ca.Function:
    return reference_function(grid)


def reference_function(grid: WeatherGrid) -> ca.Function:
    """CasADi's own linear interpolant on (t, ln p, lat, lon), each input clamped to the grid box first."""
    axes = [np.log(grid.pressures_hpa), grid.lats_deg, grid.lons_deg]
    values = np.stack([grid.u_ms, grid.v_ms, grid.t_k])
    if grid.times_s.size > 1:
        axes.insert(0, grid.times_s)
    else:
        values = values[:, 0]
    lookup = ca.interpolant("ref", "linear", [list(a) for a in axes], values.ravel(order="F"))
    sym = [ca.SX.sym(n) for n in ("t", "p", "lat", "lon")]
    t, p, lat, lon = (ca.fmin(ca.fmax(x, g[0]), g[-1]) for x, g in zip(sym, box(grid), strict=True))
    out = lookup(ca.vertcat(*(([t] if grid.times_s.size > 1 else []) + [ca.log(p), lat, lon])))
    return ca.Function("ref", sym, [out[0], out[1], out[2]])


def rows(fn: ca.Function, *pts) -> np.ndarray:
    """(3, n) outputs of a scalar-input function evaluated on 1 x n rows."""
    out = fn(*(ca.DM(np.asarray(x, dtype=float).reshape(1, -1)) for x in pts))
    return np.vstack([np.asarray(o).reshape(1, -1) for o in out])


def box(grid):
    return (grid.times_s, grid.pressures_hpa, grid.lats_deg, grid.lons_deg)


def random_points(grid, n, rng, node_fraction=0.3):
    """Uniform points in the box (uniform in ln p); each coordinate is a grid node with some probability."""
    pts = []
    for k, g in enumerate(box(grid)):
        if k == 1:
            x = np.exp(rng.uniform(np.log(g[0]), np.log(g[-1]), n))
        else:
            x = rng.uniform(g[0], g[-1], n)
        on_node = rng.random(n) < node_fraction
        x[on_node] = rng.choice(g, np.count_nonzero(on_node))
        pts.append(x)
    return pts


def cell_interior_points(grid, n, rng, margin=0.05):
    """Points whose every coordinate is at least ``margin`` of a cell away from a node (ln p for pressure)."""
    pts = []
    for k, g in enumerate(box(grid)):
        gg = np.log(g) if k == 1 else g
        i = rng.integers(0, gg.size - 1, n)
        s = rng.uniform(margin, 1.0 - margin, n)
        x = gg[i] + s * (gg[i + 1] - gg[i])
        pts.append(np.exp(x) if k == 1 else x)
    return pts


def jacobian_rows(fn: ca.Function, pts) -> np.ndarray:
    """(n, 3, 4) Jacobians d(u, v, T)/d(t, p, lat, lon) by ca.jacobian in SX, mapped over the points."""
    x = ca.SX.sym("x", 4)
    jac = ca.Function("jac_uvt", [x], [ca.jacobian(ca.vertcat(*fn(x[0], x[1], x[2], x[3])), x)])
    n = pts[0].size
    out = np.asarray(jac.map(n)(ca.DM(np.vstack(pts))))  # (3, 4 n)
    return out.reshape(3, n, 4).transpose(1, 0, 2)


def call_nodes(f: ca.Function) -> set[str]:
    return set(re.findall(r"\]\] = (\w+)\(", f.str(True)))  # call nodes print as [[..]] = f(..)


# ------------------------------------------------------------------------------------------ NumPy values


def test_numpy_matches_scipy_regular_grid_interpolator(grid):
    rng = np.random.default_rng(1)
    pts = random_points(grid, 20000, rng)
    rgi = RegularGridInterpolator(
        (grid.times_s, np.log(grid.pressures_hpa), grid.lats_deg, grid.lons_deg),
        np.stack([grid.u_ms, grid.v_ms, grid.t_k], axis=-1),
    )
    want = rgi(np.stack([pts[0], np.log(pts[1]), pts[2], pts[3]], axis=-1)).T
    np.testing.assert_allclose(np.vstack(grid.uvt(*pts)), want, rtol=0, atol=1e-12)


def test_numpy_matches_xarray_interp(grid):
    ds = grid.dataset.assign_coords(lnp=("pressure", np.log(grid.pressures_hpa))).swap_dims(
        pressure="lnp", time="time_s"
    )
    t, p, lat, lon = random_points(grid, 3000, np.random.default_rng(2))
    ref = ds.interp(
        time_s=xr.DataArray(t, dims="pt"),
        lnp=xr.DataArray(np.log(p), dims="pt"),
        latitude=xr.DataArray(lat, dims="pt"),
        longitude=xr.DataArray(lon, dims="pt"),
    )
    got = grid.uvt(t, p, lat, lon)
    for g, name in zip(got, ("u", "v", "t"), strict=True):
        np.testing.assert_allclose(g, ref[name].values, rtol=0, atol=1e-12)


def test_kernel_on_a_random_float64_grid_with_uneven_axes():
    """Values not on the 2**-k_q lattice (rounded, ~1e-12), uneven and uniform axes, 1 to 4 dimensions."""
    rng = np.random.default_rng(3)
    for ndim in (1, 2, 3, 4):
        sizes = rng.integers(2, 6, ndim)
        axes = [np.sort(rng.uniform(-5.0, 5.0, n)) if d % 2 else 0.5 * np.arange(n) for d, n in enumerate(sizes)]
        values = rng.normal(0.0, 50.0, (2, *sizes))
        kernel = MultilinearKernel(axes, values)
        pts = [rng.uniform(a[0], a[-1], 500) for a in axes]
        want = RegularGridInterpolator(axes, np.moveaxis(values, 0, -1))(np.stack(pts, axis=-1)).T
        np.testing.assert_allclose(np.vstack(kernel(*pts)), want, rtol=0, atol=1e-11)
        mesh = np.meshgrid(*axes, indexing="ij")
        at_nodes = kernel(*(m.ravel() for m in mesh))
        np.testing.assert_allclose(np.vstack(at_nodes), values.reshape(2, -1), rtol=0, atol=1e-11)


def test_numpy_clamps_to_the_box(grid):
    kernel = grid.kernel()
    rng = np.random.default_rng(4)
    coords = [rng.uniform(a[0] - 3.0 * np.ptp(a), a[-1] + 3.0 * np.ptp(a), 300) for a in kernel.axes]
    clipped = [np.clip(x, a[0], a[-1]) for x, a in zip(coords, kernel.axes, strict=True)]
    np.testing.assert_array_equal(np.vstack(kernel(*coords)), np.vstack(kernel(*clipped)))


# ---------------------------------------------------------------------------------------- CasADi values


def test_symbolic_values_match_numeric(grid, fast):
    rng = np.random.default_rng(5)
    pts = random_points(grid, 4000, rng)
    np.testing.assert_allclose(rows(fast, *pts), np.vstack(grid.uvt(*pts)), rtol=0, atol=VALUE_TOL)


def test_symbolic_values_at_every_node_are_the_file_values(grid, fast):
    mesh = np.meshgrid(*box(grid), indexing="ij")
    got = rows(fast, *(m.ravel() for m in mesh))
    want = np.vstack([a.ravel() for a in (grid.u_ms, grid.v_ms, grid.t_k)])
    np.testing.assert_array_equal(got, want)


def test_box_faces_corners_and_outside_clamp_like_the_interpolant(grid, fast, base):
    rng = np.random.default_rng(6)
    pts = random_points(grid, 600, rng)
    for k, g in enumerate(box(grid)):  # put each coordinate on a face, or beyond it, in turn
        span = g[-1] - g[0]
        sel = rng.random(600) < 0.35
        pts[k][sel] = rng.choice([g[0], g[-1], g[0] - 0.3 * span, g[-1] + 2.0 * span], np.count_nonzero(sel))
    corners = np.array(np.meshgrid(*[[g[0], g[-1]] for g in box(grid)], indexing="ij")).reshape(4, -1)
    pts = [np.concatenate([x, c]) for x, c in zip(pts, corners, strict=True)]
    np.testing.assert_allclose(rows(fast, *pts), rows(base, *pts), rtol=0, atol=VALUE_TOL)
    clipped = [np.clip(x, g[0], g[-1]) for x, g in zip(pts, box(grid), strict=True)]
    np.testing.assert_allclose(rows(fast, *pts), np.vstack(grid.uvt(*clipped)), rtol=0, atol=VALUE_TOL)


def test_nan_input_behaves_like_the_interpolant(grid, fast, base):
    pt = [np.array([70000.0, np.nan]), np.array([np.nan, 250.0]), np.array([-20.0, -20.0]), np.array([93.0, 93.0])]
    np.testing.assert_allclose(rows(fast, *pt), rows(base, *pt), rtol=0, atol=VALUE_TOL)


# ----------------------------------------------------------------------------------------- derivatives


def test_jacobian_matches_the_interpolant_inside_cells(grid, fast, base):
    rng = np.random.default_rng(7)
    pts = cell_interior_points(grid, 400, rng)
    got = jacobian_rows(fast, pts)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, jacobian_rows(base, pts), rtol=1e-10, atol=JAC_TOL)


def test_jacobian_matches_finite_differences_of_the_numpy_values(grid, fast):
    rng = np.random.default_rng(8)
    pts = cell_interior_points(grid, 200, rng, margin=0.1)
    got = jacobian_rows(fast, pts)
    steps = (1.0, 1e-4, 1e-5, 1e-5)  # s, hPa, deg, deg: well inside a cell (3 h, >= 50 hPa, 1 deg)
    for k, h in enumerate(steps):
        hi = [x + h if j == k else x for j, x in enumerate(pts)]
        lo = [x - h if j == k else x for j, x in enumerate(pts)]
        fd = (np.vstack(grid.uvt(*hi)) - np.vstack(grid.uvt(*lo))) / (2.0 * h)  # (3, n)
        scale = 1.0 + np.abs(fd)
        assert np.max(np.abs(got[:, :, k] - fd.T) / scale.T) < 1e-6, k
    assert np.ptp(got[:, 0, 2]) > 1.0  # du/dlat varies: not a trivial match


def test_jacobian_on_cell_faces_is_a_one_sided_value(grid, fast):
    rng = np.random.default_rng(9)
    pts = cell_interior_points(grid, 50, rng)
    pts[2] = np.clip(np.round(pts[2]), grid.lats_deg[1], grid.lats_deg[-2])  # on an interior latitude node
    got = jacobian_rows(fast, pts)
    eps = 1e-7
    j_lo = jacobian_rows(fast, pts[:2] + [pts[2] - eps] + pts[3:])
    j_hi = jacobian_rows(fast, pts[:2] + [pts[2] + eps] + pts[3:])
    worst = np.minimum(np.abs(got - j_lo).max(axis=(1, 2)), np.abs(got - j_hi).max(axis=(1, 2)))
    assert np.all(worst < 1e-5)  # one-sided Jacobians differ by O(1) across the face, by O(eps) along it


def test_no_derivative_calls_in_forward_or_reverse_jacobians(grid, fast):
    x = ca.SX.sym("x", 4)
    e = ca.vertcat(*[ca.vertcat(*fast(x[0] + 60 * k, x[1] + k, x[2] + 0.1 * k, x[3])) for k in range(5)])
    fj = ca.Function("fj", [x], [ca.jacobian(e, x)])
    rev = ca.Function("f", [x], [e], {"ad_weight": 1}).jacobian()
    for f in (fj, rev):
        assert call_nodes(f) <= {"weather_cells"}, call_nodes(f)
    xv = [70000.0, 200.0, -20.3, 93.4]
    np.testing.assert_allclose(np.asarray(rev(xv, 0)), np.asarray(fj(xv)), rtol=1e-12, atol=1e-12)


def test_uvt_on_symbols_is_the_fast_form(grid):
    """What the NLP builds: grid.uvt on SX symbols, whose Jacobian calls nothing but the coefficient read."""
    x = [ca.SX.sym(n) for n in ("t", "p", "lat", "lon")]
    e = ca.vertcat(*grid.uvt(*x))
    jac = ca.Function("jac_uvt", x, [ca.jacobian(e, ca.vertcat(*x))])
    assert call_nodes(jac) <= {"weather_cells"}, call_nodes(jac)
    assert "ref" not in jac.str(True)


def test_mx_graph_and_map_forward_and_reverse(grid, fast, base):
    """As a call in an MX graph, mapped: Jacobians (forward and reverse mode) equal the interpolant's."""
    rng = np.random.default_rng(10)
    n = 12
    pts = np.vstack(cell_interior_points(grid, n, rng))

    def mapped_jacobians(fn):
        x = ca.MX.sym("x", 4, n)
        y = ca.vertcat(*fn.map(n)(x[0, :], x[1, :], x[2, :], x[3, :]))  # 3 x n
        out = []
        for weight in (0, 1):  # forward, reverse
            f = ca.Function("f", [x], [ca.vec(y)], {"ad_weight": weight, "ad_weight_sp": weight})
            out.append(np.asarray(f.jacobian()(pts, 0)))
        out.append(np.asarray(ca.Function("v", [x], [y])(pts)))
        return out

    got, want = mapped_jacobians(fast), mapped_jacobians(base)
    np.testing.assert_allclose(got[2], want[2], rtol=0, atol=VALUE_TOL)
    for g in got[:2]:
        np.testing.assert_allclose(g, want[0], rtol=1e-10, atol=JAC_TOL)


def test_jacobian_inside_an_rk4_like_sx_graph(fast, base):
    """Chained lookups (the state moves with the wind), as in the interval functions: same Jacobian."""

    def chain(fn):
        z = ca.SX.sym("z", 4)  # t, p, lat, lon
        t, p, lat, lon = z[0], z[1], z[2], z[3]
        for _ in range(8):
            u, v, tk = fn(t, p, lat, lon)
            lat = lat + 60.0 * v / 111e3
            lon = lon + 60.0 * u / 111e3
            p = p + 1e-3 * (tk - 230.0)
            t = t + 60.0
        return ca.Function("chain", [z], [ca.jacobian(ca.vertcat(t, p, lat, lon), z)])

    z0 = [70000.0, 230.3, -20.37, 93.41]
    np.testing.assert_allclose(np.asarray(chain(fast)(z0)), np.asarray(chain(base)(z0)), rtol=1e-10, atol=JAC_TOL)


def test_second_derivatives_are_finite_and_those_of_the_interpolant(fast, base):
    x = ca.SX.sym("x", 4)
    xv = [70000.5, 201.0, -20.3, 93.4]
    for k in range(3):
        h_fast = ca.Function("h", [x], [ca.hessian(fast(x[0], x[1], x[2], x[3])[k], x)[0]])(xv)
        h_base = ca.Function("h", [x], [ca.hessian(base(x[0], x[1], x[2], x[3])[k], x)[0]])(xv)
        assert np.all(np.isfinite(np.asarray(h_fast)))
        np.testing.assert_allclose(np.asarray(h_fast), np.asarray(h_base), rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------------- partial evaluation


@pytest.mark.parametrize("fl_p_hpa", [150.0, 196.0, 250.0, 262.5, 350.0, 120.0, 400.0])
def test_partial_evaluation_equals_the_full_evaluation(grid, fl_p_hpa):
    """at_pressure then fix("time") -- the grid search's path -- is the 4-D kernel at that (t, p)."""
    rng = np.random.default_rng(11)
    lat = rng.uniform(-45.0, 20.0, 2000)  # also beyond the box: clamped alike
    lon = rng.uniform(75.0, 110.0, 2000)
    at_p = grid.at_pressure(fl_p_hpa)
    assert at_p.names == ("time", "latitude", "longitude")
    clamped_p = np.clip(fl_p_hpa, grid.pressures_hpa[0], grid.pressures_hpa[-1])
    for t in (64800.0, 66123.4, 75600.0, 87569.4, 97200.0, 60000.0, 99000.0):
        got = at_p.fix("time", t)(lat, lon)
        clamped_t = np.clip(t, grid.times_s[0], grid.times_s[-1])
        want = grid.kernel()(np.full(lat.size, clamped_t), np.full(lat.size, np.log(clamped_p)), lat, lon)
        np.testing.assert_allclose(np.vstack(got), np.vstack(want), rtol=0, atol=1e-12)
    two = grid.kernel().fix("latitude", -20.5).fix("time", 70000.0)  # any axis, any order
    assert two.names == ("ln_pressure", "longitude")
    want = grid.kernel()(70000.0, np.log(230.0), -20.5, 93.2)
    np.testing.assert_allclose(two(np.log(230.0), 93.2), want, rtol=0, atol=1e-12)


def test_partial_evaluation_symbolic_and_refusals(grid):
    k2 = grid.at_pressure(230.0).fix("time", 70000.0)
    lat, lon = ca.SX.sym("lat"), ca.SX.sym("lon")
    f = ca.Function("f", [lat, lon], list(k2(lat, lon)))
    pts = [np.array([-20.3, 0.5, -39.9]), np.array([93.1, 81.0, 104.9])]
    np.testing.assert_allclose(rows(f, *pts), np.vstack(k2(*pts)), rtol=0, atol=1e-10)
    with pytest.raises(ValueError, match="no axis 'pressure'"):
        k2.fix("pressure", 250.0)
    with pytest.raises(ValueError, match="only axis"):
        k2.fix("latitude", 0.0).fix("longitude", 90.0)
    with pytest.raises(TypeError, match="2 coordinates"):
        k2(0.0, 90.0, 1.0)


# ------------------------------------------------------------------------------------------ other grids


def _fields(grid, **changes):
    names = ("path", "sha256", "times_s", "pressures_hpa", "lats_deg", "lons_deg", "u_ms", "v_ms", "t_k")
    return {**{n: getattr(grid, n) for n in names}, **changes}


def test_single_time_and_windless_grids(grid):
    one = WeatherGrid(
        **_fields(grid, times_s=grid.times_s[1:2], u_ms=grid.u_ms[1:2], v_ms=grid.v_ms[1:2], t_k=grid.t_k[1:2]),
        out_of_domain="clamp",
    )
    assert one.kernel().names == ("ln_pressure", "latitude", "longitude")
    assert one.at_pressure(250.0).names == ("latitude", "longitude")
    rng = np.random.default_rng(12)
    pts = random_points(grid, 500, rng)
    pts[0] = np.full(500, grid.times_s[1])
    np.testing.assert_allclose(rows(one.casadi_function(), *pts), np.vstack(one.uvt(*pts)), rtol=0, atol=VALUE_TOL)
    np.testing.assert_allclose(np.vstack(one.uvt(*pts)), np.vstack(grid.uvt(*pts)), rtol=0, atol=1e-12)
    calm = grid.without_wind()
    got = rows(calm.casadi_function(), *pts)
    assert np.all(got[:2] == 0.0)
    np.testing.assert_allclose(got[2], rows(grid.casadi_function(), *pts)[2], rtol=0, atol=VALUE_TOL)


def test_functions_are_cached_and_smooth_grids_have_no_kernel(grid, fast):
    assert grid.casadi_function() is fast
    assert grid.with_policy("clamp").casadi_function() is fast
    assert grid.with_policy("clamp").kernel() is grid.kernel()
    smooth = WeatherGrid(**_fields(grid), method="smooth")
    with pytest.raises(ValueError, match="linear"):
        smooth.kernel()
    with pytest.raises(ValueError, match="linear"):
        smooth.at_pressure(250.0)


def test_kernel_refuses_bad_tables():
    with pytest.raises(ValueError, match="not finite"):
        MultilinearKernel([[0.0, 1.0]], [[0.0, np.nan]])
    with pytest.raises(ValueError, match="ascending"):
        MultilinearKernel([[1.0, 0.0]], [[0.0, 1.0]])
    with pytest.raises(ValueError, match="do not fit"):
        MultilinearKernel([[0.0, 1.0, 2.0]], [[0.0, 1.0]])
