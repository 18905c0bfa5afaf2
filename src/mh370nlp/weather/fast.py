"""The multilinear weather lookup with cheap derivatives, for the NLP graph.

Why: ``WeatherGrid.casadi_function()`` wraps one ``ca.interpolant(..., "linear")``.  Inside an SX graph that
interpolant is a *call node*, and CasADi differentiates a call node by calling a derivative function of the
callee once per direction: ``ca.jacobian`` of 80 lookups of 4 symbols adds 4 x 80 calls of
``fwd1_wrap_weather_table`` (an MX function around ``LinearInterpolantJac``); a reverse-mode Jacobian adds
one reverse call per lookup and *output* direction.  Call nodes are what costs (~0.15 us of overhead each,
plus their work), while an SX instruction costs ~1-2 ns.

What :func:`fast_casadi_function` builds instead
------------------------------------------------
The same piecewise-multilinear function, written so that the one call node left has a *structurally zero*
derivative and the derivative of the lookup is a handful of SX multiply-adds:

1. Clamp each input to the grid box exactly as the baseline does (``fmin(fmax(x, lo), hi)``); take ``ln p``.
2. Per axis, the cell index ``i`` (``floor((x - x0) / h)`` capped at ``n - 2`` on an exactly uniform axis;
   on an uneven one -- ``ln p`` -- the count of interior nodes ``<= x``) and the local coordinate ``s`` in
   [0, 1], ``s = (x - x_i) / (x_{i+1} - x_i)``.  ``floor`` and comparisons have derivative 0, so
   ``ds/dx = 1 / (x_{i+1} - x_i)`` as in the interpolant.
3. ONE call of a table with the flattened cell index as input.  It returns the 2**D coefficients per output
   of the cell's multilinear polynomial ``P(s) = sum_a C_a prod_d s_d**a_d`` (``a`` in {0,1}**D; D = 4, or 3
   for a single analysis time): 48 numbers for (u, v, T).  The coefficients are the transform
   ``(V0, V1) -> (V0, V1 - V0)`` of the cell's corner values along every axis.
4. Cut the derivative of ``s``: ``sf = floor(s * 2**53) * 2**-53`` (within 1.2e-16 of ``s``, derivative
   structurally 0).  Evaluate ``P(sf)`` and its gradient ``g = dP/ds(sf)`` together by Horner's rule, and
   return ``P(sf) + sum_d g_d * (s_d - sf_d)``.  The value is ``P(s)`` to ~1e-16 of a cell (``P`` is
   multilinear); the derivative is ``sum_d g_d ds_d`` -- the multilinear gradient -- because ``P(sf)`` and
   ``g`` have none.  So a derivative direction costs 4 multiply-adds per output, forward or reverse.

How the table call is kept out of the derivatives: the table is a 1-D ``"linear"`` interpolant over the
integer cell index (``lookup_mode="exact"``) declared non-differentiable (``is_diff_in``/``is_diff_out``
false), so CasADi's AD never creates a derivative call for it; but it leaves the sensitivity of a
non-differentiable output undefined (NaN, or a stale work-vector entry). So the coefficients are stored as
*integers* (``C * 2**k_q``, one power of two per output, chosen so that every coefficient stays below 2**49),
with an offset of +0.25, and read back through ``floor``: it returns the integer unchanged, and its
structurally zero partial derivative removes whatever that sensitivity is in CasADi's symbolic simplification
(``0 * x -> 0``, even for NaN). The final ``* 2**-k_q`` is exact. Result: the lookup and its derivatives are
SX expressions; a Jacobian of it contains no call at all, in forward or reverse mode, in SX or MX graphs,
under ``map``.

Why it is exact: inside a cell, the linear interpolant is the unique multilinear function through the
cell's 2**D corner values, and so is ``P`` -- its coefficients are an exact integer transform of the
corner values.  The departures from the baseline are (a) the corner values rounded to multiples of
2**-k_q (k_q = 49 - D - e_q with 2**e_q > max|V_q|: for the shipped grid k_q >= 37, so at most 2**-38 =
3.6e-12 m/s or K; and its float32 data, multiples of 2**-37 where |V| >= 2**-14, are stored exactly), (b)
``s - sf`` (< 1.2e-16 of a cell), (c) evaluation order: ~1e-13 in all.  The gradient is the multilinear
gradient inside a cell and one of the one-sided values on a cell face, as the interpolant's.  Second
derivatives vanish except for the chain rule through the clamp and ``ln p`` -- as for the baseline, whose
``LinearInterpolantJac`` also has a zero derivative (the NLP uses Gauss-Newton).

Costs (``bench/bench_interp.py``, shipped grid, per lookup): the Jacobian of the 80-lookup test function is
~5x cheaper (0.73 against 3.6 us; in reverse mode 0.9 against ~250 us), the Jacobian of the NLP's interval
function ~1.8x and of it mapped over 110 intervals ~2.4x (the dynamics' own derivatives are the rest);
evaluating values is 1.3x (interval function) to 1.8x (bare lookups) dearer: 48 table outputs and ~330 SX
instructions against one 3-output interpolant.  Memory: 3 * 2**D doubles per grid *cell* (16 times the
node values for D = 4: 6.3 MB for the shipped 4x5x56x26 grid) -- mind large grids, and code generation
(the table becomes a C constant array).

Only ``method="linear"`` grids have this form; smooth (B-spline) grids raise :class:`ValueError`.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np

from .grid import WeatherGrid

__all__ = ["fast_casadi_function"]

_CACHE_KEY = "fast_function"
_MAX_COEF_LOG2 = 49  # |stored coefficient| <~ 2**49, so m + 0.25 is exact in a double (53-bit mantissa)
_OFFSET = 0.25  # floor(m + 0.25) == m for an integer m, robust to a rounding-level error in the table read


def fast_casadi_function(grid: WeatherGrid) -> ca.Function:
    """``weather(t_s, p_hpa, lat_deg, lon_deg) -> (u_ms, v_ms, t_k)``: the grid's multilinear interpolant
    (same values, same first derivatives as ``grid.casadi_function()``), built so that its derivatives are
    plain SX arithmetic (see the module docstring).

    Scalar inputs (s after 2014-03-07T00Z, hPa, deg, deg), each clamped to the grid box; an SX function that
    inlines into SX graphs, works as a call in MX graphs and with ``.map``.  Built once per grid and cached
    with the grid's interpolants (shared by :meth:`WeatherGrid.with_policy` copies).
    """
    if grid.method != "linear":
        raise ValueError(f"fast_casadi_function needs a grid with method='linear', not {grid.method!r}")
    cache = grid._cache  # the grid's lazily built interpolants live here; this is one more
    if _CACHE_KEY not in cache:
        cache[_CACHE_KEY] = _build(grid)
    return cache[_CACHE_KEY]


# ----------------------------------------------------------------------------------------------- building


def _axes_and_values(grid: WeatherGrid) -> tuple[list[np.ndarray], np.ndarray, list[int]]:
    """Interpolation axes (t, ln p, lat, lon -- without t for a single time), values (3, *nodes) and the
    positions of the axes among the four inputs."""
    values = np.stack([grid.u_ms, grid.v_ms, grid.t_k]).astype(float)
    axes = [grid.times_s, np.log(grid.pressures_hpa), grid.lats_deg, grid.lons_deg]
    inputs = [0, 1, 2, 3]
    if grid.times_s.size == 1:  # a single analysis: no time axis to interpolate along
        axes, values, inputs = axes[1:], values[:, 0], inputs[1:]
    return [np.asarray(a, dtype=float) for a in axes], values, inputs


def _scale_exponents(values: np.ndarray, ndim: int) -> list[int]:
    """Per output q, k_q such that every coefficient of values * 2**k_q is below 2**_MAX_COEF_LOG2."""
    ks = []
    for q in range(values.shape[0]):
        vmax = float(np.max(np.abs(values[q])))
        e = int(np.frexp(vmax)[1]) if vmax > 0.0 else 0  # vmax < 2**e
        # corner values < 2**(e + k); a coefficient sums 2**ndim of them with signs: < 2**(e + k + ndim)
        ks.append(_MAX_COEF_LOG2 - ndim - e)
    return ks


def coefficient_table(values: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Integer multilinear coefficients per cell.

    ``values``: (n_out, n_0, ..., n_{D-1}) node values.  Returns ``(table, ks)``: ``table`` of shape
    (n_cells, n_out * 2**D), cells in C order of their per-axis indices, columns ``q * 2**D + a`` where the
    bits of ``a`` (most significant = axis 0) are the exponents of ``s_d`` in coefficient ``a`` of output
    ``q``; entries are integers equal to ``coefficient * 2**ks[q]`` (from corner values rounded to multiples
    of ``2**-ks[q]``).
    """
    n_out, *nodes = values.shape
    ndim = len(nodes)
    ncell = [n - 1 for n in nodes]
    ks = _scale_exponents(values, ndim)
    scaled = np.stack([np.round(np.ldexp(values[q], ks[q])) for q in range(n_out)])
    # corners: (n_out, 2, ..., 2, *ncell), corner bit d = upper node along axis d
    corners = np.empty((n_out,) + (2,) * ndim + tuple(ncell))
    for c in itertools.product((0, 1), repeat=ndim):
        block = tuple(slice(b, b + n) for b, n in zip(c, ncell, strict=True))  # the nodes at corner c of each cell
        corners[(slice(None),) + c] = scaled[(slice(None),) + block]
    coef = corners
    for d in range(ndim):  # along each corner axis: (v0, v1) -> (v0, v1 - v0)
        ax = 1 + d
        lo = np.take(coef, 0, axis=ax)
        hi = np.take(coef, 1, axis=ax)
        coef = np.stack([lo, hi - lo], axis=ax)
    table = coef.reshape(n_out * 2**ndim, -1).T  # (n_cells, n_out * 2**D)
    # < 2**49 but for rounding up to 2**(e + k) at the largest value; 2**50 still leaves m + 0.25 exact.
    if not np.all(np.abs(table) <= 2.0 ** (_MAX_COEF_LOG2 + 1)):
        raise ValueError("weather values are not finite")
    return np.ascontiguousarray(table), ks


def _cell_coordinate(x: ca.SX, nodes: np.ndarray) -> tuple[ca.SX, ca.SX]:
    """(cell index, local coordinate s in [0, 1]) of a clamped coordinate ``x`` on the ascending ``nodes``."""
    n = nodes.size
    h = nodes[1] - nodes[0]
    if np.array_equal(nodes, nodes[0] + h * np.arange(n)):  # exactly uniform (1-degree, 3-hourly grids)
        u = (x - nodes[0]) / h
        i = ca.fmin(ca.floor(u), n - 2)  # u >= 0 after the clamp; the last node belongs to the last cell
        return i, u - i
    # Uneven axis (ln p): i = number of interior nodes at or below x; the cell's lower node and inverse width
    # follow by the same steps (0/1 indicators times the jumps).
    inv_w = 1.0 / np.diff(nodes)
    i = ca.SX(0.0)
    lower = ca.SX(float(nodes[0]))
    scale = ca.SX(float(inv_w[0]))
    for k in range(1, n - 1):
        b = x >= float(nodes[k])
        i = i + b
        lower = lower + b * float(nodes[k] - nodes[k - 1])
        scale = scale + b * float(inv_w[k] - inv_w[k - 1])
    return i, (x - lower) * scale


def _stop(s: ca.SX) -> ca.SX:
    """``s`` (in [0, 1]) truncated to a multiple of 2**-53 through ``floor``: within 1.2e-16 of ``s``, and
    with a structurally zero derivative."""
    return ca.floor(s * 2.0**53) * 2.0**-53


def _value_and_gradient(coefs: list, s: list) -> tuple:
    """Value and gradient (list over the axes) of ``sum_a coefs[a] prod_d s[d]**bit_d(a)``, where the bit of
    axis 0 is the most significant bit of ``a``: Horner's rule along axis 0, recursively."""
    if not s:
        return coefs[0], []
    half = len(coefs) // 2
    a, grad_a = _value_and_gradient(coefs[:half], s[1:])
    b, grad_b = _value_and_gradient(coefs[half:], s[1:])
    return a + s[0] * b, [b] + [ga + s[0] * gb for ga, gb in zip(grad_a, grad_b, strict=True)]


def _build(grid: WeatherGrid) -> ca.Function:
    axes, values, inputs = _axes_and_values(grid)
    ndim = len(axes)
    n_out = values.shape[0]
    table, ks = coefficient_table(values)
    n_cells = table.shape[0]
    if n_cells == 1:  # the 1-D table interpolant needs two nodes
        table = np.vstack([table, table])
    n_rows = table.shape[0]
    lookup = ca.interpolant(
        "weather_cells",
        "linear",
        [np.arange(n_rows, dtype=float).tolist()],
        (table + _OFFSET).ravel(order="C").tolist(),  # row = cell, the n_out * 2**D outputs fastest
        {"lookup_mode": ["exact"], "is_diff_in": [False], "is_diff_out": [False]},
    )

    names = ["t_s", "p_hpa", "lat_deg", "lon_deg"]
    sym = [ca.SX.sym(n) for n in names]
    box = (grid.times_s, grid.pressures_hpa, grid.lats_deg, grid.lons_deg)
    clamped = [ca.fmin(ca.fmax(x, float(g[0])), float(g[-1])) for x, g in zip(sym, box, strict=True)]
    coords = [clamped[0], ca.log(clamped[1]), clamped[2], clamped[3]]

    index = []
    local = []
    for ax, nodes in zip(inputs, axes, strict=True):
        i, s = _cell_coordinate(coords[ax], nodes)
        index.append(i)
        local.append(s)
    ncell = [a.size - 1 for a in axes]
    strides = [int(np.prod(ncell[d + 1 :])) for d in range(ndim)]
    flat = index[-1]
    for d in range(ndim - 1):
        flat = flat + strides[d] * index[d]

    coef = lookup(flat)
    frozen = [_stop(s) for s in local]  # s with the derivative cut: the patch is evaluated here ...
    step = [s - f for s, f in zip(local, frozen, strict=True)]  # ... and continued to s to first order
    nc = 2**ndim
    out = []
    for q in range(n_out):
        c = [ca.floor(coef[q * nc + a]) for a in range(nc)]  # the stored integers; d/d(anything) = 0
        value, grad = _value_and_gradient(c, frozen)
        for g, ds in zip(grad, step, strict=True):
            value = value + g * ds  # the only terms with a derivative: d(value) = sum_d grad_d ds_d
        out.append(value * 2.0 ** (-ks[q]))
    return ca.Function("weather", sym, out, names, ["u_ms", "v_ms", "t_k"])
