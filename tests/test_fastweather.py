"""fast_casadi_function: the baseline multilinear interpolant's values and first derivatives, without
derivative calls in the graph.

References: ``WeatherGrid.uvt`` (numeric, scipy) and the file's node values for values; the Jacobian of
``WeatherGrid.casadi_function()`` (CasADi's own linear interpolant) for derivatives.
"""

from __future__ import annotations

import re

import casadi as ca
import numpy as np
import pytest

from mh370nlp.weather.fast import coefficient_table, fast_casadi_function
from mh370nlp.weather.grid import WeatherGrid, open_weather

VALUE_TOL = 1e-10
JAC_TOL = 1e-8


@pytest.fixture(scope="module")
def grid(weather_nc) -> WeatherGrid:
    return open_weather(weather_nc)


@pytest.fixture(scope="module")
def fast(grid) -> ca.Function:
    return fast_casadi_function(grid)


def rows(fn: ca.Function, *pts) -> np.ndarray:
    """(3, n) outputs of a scalar-input function evaluated on 1 x n rows."""
    out = fn(*(ca.DM(np.asarray(x, dtype=float).reshape(1, -1)) for x in pts))
    return np.vstack([np.asarray(o).reshape(1, -1) for o in out])


def axes(grid):
    return (grid.times_s, grid.pressures_hpa, grid.lats_deg, grid.lons_deg)


def random_points(grid, n, rng, node_fraction=0.3):
    """Uniform points in the box (uniform in ln p); each coordinate is a grid node with some probability."""
    pts = []
    for k, g in enumerate(axes(grid)):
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
    for k, g in enumerate(axes(grid)):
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


# ----------------------------------------------------------------------------------------------- values


def test_values_match_numeric_interpolation(grid, fast):
    rng = np.random.default_rng(1)
    pts = random_points(grid, 4000, rng)
    np.testing.assert_allclose(rows(fast, *pts), np.vstack(grid.uvt(*pts)), rtol=0, atol=VALUE_TOL)


def test_values_at_every_node_are_the_file_values(grid, fast):
    mesh = np.meshgrid(*axes(grid), indexing="ij")
    got = rows(fast, *(m.ravel() for m in mesh))
    want = np.vstack([a.ravel() for a in (grid.u_ms, grid.v_ms, grid.t_k)])
    np.testing.assert_allclose(got, want, rtol=0, atol=VALUE_TOL)


def test_box_faces_corners_and_outside_clamp_like_the_baseline(grid, fast):
    rng = np.random.default_rng(2)
    pts = random_points(grid, 600, rng)
    for k, g in enumerate(axes(grid)):  # put each coordinate on a face, or beyond it, in turn
        span = g[-1] - g[0]
        sel = rng.random(600) < 0.35
        pts[k][sel] = rng.choice([g[0], g[-1], g[0] - 0.3 * span, g[-1] + 2.0 * span], np.count_nonzero(sel))
    corners = np.array(np.meshgrid(*[[g[0], g[-1]] for g in axes(grid)], indexing="ij")).reshape(4, -1)
    pts = [np.concatenate([x, c]) for x, c in zip(pts, corners, strict=True)]
    np.testing.assert_allclose(rows(fast, *pts), rows(grid.casadi_function(), *pts), rtol=0, atol=VALUE_TOL)
    clipped = [np.clip(x, g[0], g[-1]) for x, g in zip(pts, axes(grid), strict=True)]
    np.testing.assert_allclose(rows(fast, *pts), np.vstack(grid.uvt(*clipped)), rtol=0, atol=VALUE_TOL)


def test_nan_input_behaves_like_the_baseline(grid, fast):
    pt = [np.array([70000.0, np.nan]), np.array([np.nan, 250.0]), np.array([-20.0, -20.0]), np.array([93.0, 93.0])]
    np.testing.assert_allclose(rows(fast, *pt), rows(grid.casadi_function(), *pt), rtol=0, atol=VALUE_TOL)


# ----------------------------------------------------------------------------------------- derivatives


def test_jacobian_matches_the_interpolant_inside_cells(grid, fast):
    rng = np.random.default_rng(3)
    pts = cell_interior_points(grid, 400, rng)
    got = jacobian_rows(fast, pts)
    want = jacobian_rows(grid.casadi_function(), pts)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=JAC_TOL)


def test_jacobian_on_cell_faces_is_a_one_sided_value(grid, fast):
    rng = np.random.default_rng(4)
    pts = cell_interior_points(grid, 50, rng)
    pts[2] = np.clip(np.round(pts[2]), grid.lats_deg[1], grid.lats_deg[-2])  # on an interior latitude node
    got = jacobian_rows(fast, pts)
    eps = 1e-7
    lo = pts[:2] + [pts[2] - eps] + pts[3:]
    hi = pts[:2] + [pts[2] + eps] + pts[3:]
    j_lo, j_hi = jacobian_rows(fast, lo), jacobian_rows(fast, hi)
    worst = np.minimum(np.abs(got - j_lo).max(axis=(1, 2)), np.abs(got - j_hi).max(axis=(1, 2)))
    assert np.all(worst < 1e-5)  # one-sided Jacobians differ by O(1) across the face, by O(eps) along it


def test_no_derivative_calls_in_forward_or_reverse_jacobians(grid, fast):
    x = ca.SX.sym("x", 4)
    e = ca.vertcat(*[ca.vertcat(*fast(x[0] + 60 * k, x[1] + k, x[2] + 0.1 * k, x[3])) for k in range(5)])
    fj = ca.Function("fj", [x], [ca.jacobian(e, x)])
    rev = ca.Function("f", [x], [e], {"ad_weight": 1}).jacobian()
    for f in (fj, rev):
        called = set(re.findall(r"\]\] = (\w+)\(", f.str(True)))  # call nodes: [[..]] = f(..)
        assert called <= {"weather_cells"}, called
    xv = [70000.0, 200.0, -20.3, 93.4]
    np.testing.assert_allclose(np.asarray(rev(xv, 0)), np.asarray(fj(xv)), rtol=1e-12, atol=1e-12)


def test_mx_graph_and_map_forward_and_reverse(grid, fast):
    """As a call in an MX graph, mapped: Jacobians (forward and reverse mode) equal the baseline's."""
    rng = np.random.default_rng(5)
    n = 12
    pts = np.vstack(cell_interior_points(grid, n, rng))
    base = grid.casadi_function()

    def mapped_jacobians(fn):
        x = ca.MX.sym("x", 4, n)
        y = fn.map(n)(x[0, :], x[1, :], x[2, :], x[3, :])
        y = ca.vertcat(*y)  # 3 x n
        e = ca.vec(y)
        out = []
        for weight in (0, 1):  # forward, reverse
            f = ca.Function("f", [x], [e], {"ad_weight": weight, "ad_weight_sp": weight})
            out.append(np.asarray(f.jacobian()(pts, 0)))
        out.append(np.asarray(ca.Function("v", [x], [y])(pts)))
        return out

    got, want = mapped_jacobians(fast), mapped_jacobians(base)
    np.testing.assert_allclose(got[2], want[2], rtol=0, atol=VALUE_TOL)
    for g in got[:2]:
        np.testing.assert_allclose(g, want[0], rtol=1e-10, atol=JAC_TOL)


def test_jacobian_inside_an_rk4_like_sx_graph(grid, fast):
    """Chained lookups (the state moves with the wind), as in the interval functions: same Jacobian."""
    base = grid.casadi_function()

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


def test_second_derivatives_are_finite_and_those_of_the_baseline(grid, fast):
    x = ca.SX.sym("x", 4)
    xv = [70000.5, 201.0, -20.3, 93.4]
    for k in range(3):
        h_fast = ca.Function("h", [x], [ca.hessian(fast(x[0], x[1], x[2], x[3])[k], x)[0]])(xv)
        h_base = ca.Function("h", [x], [ca.hessian(grid.casadi_function()(x[0], x[1], x[2], x[3])[k], x)[0]])(xv)
        assert np.all(np.isfinite(np.asarray(h_fast)))
        np.testing.assert_allclose(np.asarray(h_fast), np.asarray(h_base), rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------------------------------ other grids


def test_single_time_and_windless_grids(grid):
    one = WeatherGrid(
        path=grid.path,
        sha256="",
        times_s=grid.times_s[1:2],
        pressures_hpa=grid.pressures_hpa,
        lats_deg=grid.lats_deg,
        lons_deg=grid.lons_deg,
        u_ms=grid.u_ms[1:2],
        v_ms=grid.v_ms[1:2],
        t_k=grid.t_k[1:2],
        out_of_domain="clamp",
    )
    rng = np.random.default_rng(6)
    pts = random_points(grid, 500, rng)
    pts[0] = np.full(500, grid.times_s[1])
    np.testing.assert_allclose(rows(fast_casadi_function(one), *pts), np.vstack(one.uvt(*pts)), rtol=0, atol=VALUE_TOL)
    calm = grid.without_wind()
    got = rows(fast_casadi_function(calm), *pts)
    assert np.all(got[:2] == 0.0)
    np.testing.assert_allclose(got[2], rows(fast_casadi_function(grid), *pts)[2], rtol=0, atol=VALUE_TOL)


def test_coefficient_table_reproduces_corner_values():
    rng = np.random.default_rng(7)
    values = rng.normal(0.0, 30.0, (2, 3, 4, 2)).astype(np.float32).astype(float)
    table, ks = coefficient_table(values)
    assert table.shape == (2 * 3 * 1, 2 * 8)
    assert np.all(table == np.round(table))
    # cell (1, 2, 0), corner (1, 0, 1) of output 1: sum of the coefficients whose bits lie within the corner
    cell = (1 * 3 + 2) * 1 + 0
    coef = table[cell, 8:16] * 2.0 ** -ks[1]
    corner = (1, 0, 1)
    total = sum(coef[a] for a in range(8) if all(((a >> (2 - d)) & 1) <= corner[d] for d in range(3)))
    assert total == pytest.approx(values[1, 1 + 1, 2 + 0, 0 + 1], abs=1e-12)


def test_smooth_grid_is_refused_and_functions_are_cached(grid, fast):
    assert fast_casadi_function(grid) is fast
    assert fast_casadi_function(grid.with_policy("clamp")) is fast
    with pytest.raises(ValueError, match="linear"):
        fast_casadi_function(WeatherGrid(**{**_fields(grid), "method": "smooth"}))


def _fields(grid):
    names = ("path", "sha256", "times_s", "pressures_hpa", "lats_deg", "lons_deg", "u_ms", "v_ms", "t_k")
    return {n: getattr(grid, n) for n in names}
