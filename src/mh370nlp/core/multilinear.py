"""The piecewise-multilinear interpolant, written once for NumPy and CasADi.

A :class:`MultilinearKernel` holds node values on a rectilinear grid (ascending axes) and evaluates the
function that is multilinear inside every cell and takes the node values at the nodes -- what
``ca.interpolant(..., "linear")`` and scipy's ``RegularGridInterpolator`` compute.  The same code serves
NumPy arrays (vectorised, e.g. the grid search) and CasADi SX/MX expressions (the NLP graph), through
:mod:`mh370nlp.core.ops`; inputs are clamped to the grid box first (no extrapolation).

Why not ``ca.interpolant``: inside an SX graph an interpolant is a *call node*, and CasADi differentiates a
call node by calling a derivative function of the callee once per direction (``ca.jacobian`` of 80 lookups
of 4 symbols adds 4 x 80 calls of an MX ``LinearInterpolantJac`` wrapper; a reverse-mode Jacobian one per
lookup and *output* direction), and a call costs far more than an SX instruction (docs/performance.md).
Here the one call left has a *structurally zero* derivative and the lookup's derivative is a handful of SX
multiply-adds.

How a point is evaluated
------------------------
1. Clamp each coordinate to its axis (``fmin(fmax(x, lo), hi)``).
2. Per axis, the cell index ``i`` and the local coordinate ``s`` in [0, 1], ``s = (x - x_i) / (x_{i+1} -
   x_i)``: on an exactly uniform axis ``i = min(floor((x - x_0) / h), n - 2)``; on an uneven one (``ln p``)
   ``i`` is the count of interior nodes ``<= x`` and the cell's lower node and width follow from the same
   comparisons (as sums of steps, or selected where the sums would not land exactly on the nodes).
   ``floor`` and comparisons have derivative 0, so ``ds/dx = 1 / (x_{i+1} - x_i)``.
3. Read the cell's coefficients: the 2**D coefficients per output of the cell's multilinear polynomial
   ``P(s) = sum_a C_a prod_d s_d**a_d`` (``a`` in {0,1}**D).  They are the transform ``(V0, V1) -> (V0, V1 -
   V0)`` of the cell's corner values along every axis.
4. Evaluate ``P`` by Horner's rule.  Symbolically, first cut the derivative of ``s``: ``sf = floor(s *
   2**53) * 2**-53`` (within 1.2e-16 of ``s``, derivative structurally 0); evaluate ``P(sf)`` and its gradient
   ``g = dP/ds(sf)`` together and return ``P(sf) + sum_d g_d * (s_d - sf_d)``.  The value is ``P(s)`` to
   ~1e-16 of a cell (``P`` is multilinear); the derivative is ``sum_d g_d ds_d`` -- the multilinear gradient --
   because ``P(sf)`` and ``g`` have none: a derivative direction costs D multiply-adds per output, forward or
   reverse.  In NumPy there is no derivative to cut: ``P(s)`` alone.

The symbolic coefficient read (step 3) is ONE call of a 1-D ``"linear"`` interpolant over the integer flat
cell index (``lookup_mode="exact"``), declared non-differentiable (``is_diff_in``/``is_diff_out`` false), so
CasADi's AD never creates a derivative call for it; but it leaves the sensitivity of a non-differentiable
output undefined (NaN, or a stale work-vector entry).  So the coefficients are stored as *integers*
(``C * 2**k_q``, one power of two per output, every one below 2**50), with an offset of +0.25, and read back
through ``floor``: it returns the integer unchanged, and its structurally zero partial derivative removes
whatever that sensitivity is in CasADi's symbolic simplification (``0 * x -> 0``, even for NaN).  The final
``* 2**-k_q`` is exact.  Result: the lookup and its derivatives are SX expressions; a Jacobian of it
contains no call but the coefficient read, in forward or reverse mode, in SX or MX graphs, under ``map``.
In NumPy the read is a gather from the same table.

Why it is exact: inside a cell, the linear interpolant is the unique multilinear function through the
cell's 2**D corner values, and so is ``P``.  The node values are rounded to multiples of 2**-k_q first
(k_q = 49 - D - e_q with 2**e_q > max|V_q|: for the shipped grid k_q >= 37, so at most 2**-38 = 3.6e-12 m/s
or K; its float32 data, multiples of 2**-37 where |V| >= 2**-14, are kept exactly); the coefficients are
then exact integer sums of them, and a node's value (``s`` in {0, 1}) is reproduced exactly.  Between
nodes the departures from ``RegularGridInterpolator`` are the rounding, ``s - sf`` (symbolic only) and
evaluation order: ~1e-13 in all.  The gradient is the multilinear gradient inside a cell and one of the
one-sided values on a cell face, as the interpolant's.  Second derivatives vanish except through the clamp
and the caller's coordinate transforms (``ln p``), as for ``ca.interpolant``'s ``LinearInterpolantJac``.

Partial evaluation (:meth:`MultilinearKernel.fix`): with one coordinate fixed, the function of the others
is multilinear again, with the coefficients ``C_lo + s C_hi`` of the fixed axis's cell: a kernel on fewer
axes, evaluated by the same code.  The grid search fixes pressure once per chunk and time once per RK4
stage, then evaluates a bilinear (lat, lon) kernel per trajectory.

Memory: n_out * 2**D doubles per grid *cell* (16 times the node values for D = 4: 6.3 MB for the shipped
4 x 5 x 56 x 26 grid, twice that once the symbolic table exists) -- mind large grids, and code generation
(the table becomes a C constant array).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from . import ops

__all__ = ["MultilinearKernel"]

_MAX_COEF_LOG2 = 49  # |stored coefficient| <~ 2**49, so m + 0.25 is exact in a double (53-bit mantissa)
_OFFSET = 0.25  # floor(m + 0.25) == m for an integer m, robust to a rounding-level error in the table read
_STOP = 2.0**53  # s in [0, 1] truncated to multiples of 2**-53: the derivative-stopping floor


class MultilinearKernel:
    """The multilinear interpolant of ``values`` (n_out, n_0, ..., n_{D-1}) on the ascending ``axes``
    (D arrays of at least 2 nodes), named ``names``.

    Call it with D coordinates (NumPy scalars or arrays that broadcast, no NaN; or CasADi scalars) to get
    a tuple of n_out values; each coordinate is clamped to its axis first.
    """

    def __init__(self, axes: Sequence[Any], values: Any, names: Sequence[str] | None = None):
        axes = tuple(np.asarray(a, dtype=float) for a in axes)
        values = np.asarray(values, dtype=float)
        ndim = len(axes)
        if values.ndim != ndim + 1 or values.shape[1:] != tuple(a.size for a in axes):
            raise ValueError(f"values of shape {values.shape} do not fit axes of sizes {[a.size for a in axes]}")
        for a in axes:
            if a.ndim != 1 or a.size < 2 or not np.all(np.diff(a) > 0.0):
                raise ValueError("every kernel axis must be 1-D, strictly ascending, with at least 2 nodes")
        if not np.all(np.isfinite(values)):
            raise ValueError("kernel values are not finite")
        # Round the node values to multiples of 2**-k_q so that the coefficients are exact sums of them.
        ks = _scale_exponents(values, ndim)
        rounded = np.stack([np.ldexp(np.round(np.ldexp(values[q], k)), -k) for q, k in enumerate(ks)])
        names = tuple(names) if names is not None else tuple(f"x{d}" for d in range(ndim))
        if len(names) != ndim:
            raise ValueError(f"{len(names)} names for {ndim} axes")
        self._init([_AxisCells(a) for a in axes], _coefficients(rounded), names)

    @classmethod
    def _from_coefficients(cls, cells: list[_AxisCells], coef: np.ndarray, names: tuple[str, ...]):
        new = cls.__new__(cls)
        new._init(cells, coef, names)
        return new

    def _init(self, cells: list[_AxisCells], coef: np.ndarray, names: tuple[str, ...]) -> None:
        self._cells = cells
        self.axes = tuple(c.nodes for c in cells)
        self.names = names
        self.ndim = len(cells)
        self.n_out = coef.shape[0]
        # coef: (n_out, 2, ..., 2, *cells); bit axis 1 + d is the power of s_d, cell axis 1 + D + d its cell
        self._coef = np.ascontiguousarray(coef)
        self._coef.setflags(write=False)
        self._columns = self._coef.reshape(self.n_out * 2**self.ndim, -1)  # (n_out * 2**D, n_cells), C order
        n_cells = [c.n - 1 for c in cells]
        self._strides = [float(math.prod(n_cells[d + 1 :])) for d in range(self.ndim)]
        self._symbolic_table: ca.Function | None = None
        self._ks: list[int] = []

    def __repr__(self) -> str:
        shape = " x ".join(f"{n} {a.size}" for n, a in zip(self.names, self.axes, strict=True))
        return f"MultilinearKernel({shape}, {self.n_out} outputs)"

    # ----------------------------------------------------------------------------------------- evaluation

    def __call__(self, *coords: Any) -> tuple[Any, ...]:
        if len(coords) != self.ndim:
            raise TypeError(f"the kernel takes {self.ndim} coordinates ({', '.join(self.names)}), got {len(coords)}")
        symbolic = ops.is_symbolic(*coords)
        if not symbolic:
            coords = [np.asarray(x, dtype=float) for x in coords]
            if len({x.shape for x in coords}) > 1:
                coords = np.broadcast_arrays(*coords)
        index, local = [], []
        for cells, x in zip(self._cells, coords, strict=True):
            i, s = cells.locate(x)
            index.append(i)
            local.append(s)
        flat = index[-1]
        for d in range(self.ndim - 1):
            flat = flat + self._strides[d] * index[d]
        if symbolic:
            coefs, scales = self._read_symbolic(flat)
            frozen = [ops.floor(s * _STOP) * (1.0 / _STOP) for s in local]  # s with the derivative cut ...
            steps = [s - f for s, f in zip(local, frozen, strict=True)]
        else:
            coefs, scales = self._read_numeric(flat), []
            frozen = local
        nc = 2**self.ndim
        out = []
        for q in range(self.n_out):
            value, grad = _horner(coefs[q * nc : (q + 1) * nc], frozen, symbolic)
            if symbolic:
                for g, ds in zip(grad, steps, strict=True):
                    value = value + g * ds  # ... continued to s to first order: the only derivative terms
                value = value * scales[q]
            out.append(value)
        return tuple(out)

    def _read_numeric(self, flat: np.ndarray) -> list[np.ndarray]:
        idx = flat.astype(np.intp)
        # 1-D gathers from contiguous columns (fast); the indices are in range, and mode="clip" skips the check.
        return [col.take(idx, mode="clip") for col in self._columns]

    def _read_symbolic(self, flat) -> tuple[list, list[float]]:
        table = self._table_function()
        raw = table(flat)
        coefs = [ops.floor(raw[j]) for j in range(raw.shape[0])]  # the stored integers; d/d(anything) = 0
        return coefs, [2.0 ** (-k) for k in self._ks]

    def _table_function(self) -> ca.Function:
        """The non-differentiable CasADi lookup cell index -> integer coefficients (built on first use)."""
        if self._symbolic_table is None:
            self._ks = _scale_exponents(self._coef.reshape(self.n_out, -1), 0)
            ints = np.stack([np.round(np.ldexp(c, k)) for c, k in zip(self._coef, self._ks, strict=True)])
            table = ints.reshape(self.n_out * 2**self.ndim, -1).T  # (n_cells, n_out * 2**D): a row per cell
            if table.shape[0] == 1:  # the 1-D table interpolant needs two nodes
                table = np.vstack([table, table])
            self._symbolic_table = ca.interpolant(
                "weather_cells",
                "linear",
                [np.arange(table.shape[0], dtype=float).tolist()],
                (table + _OFFSET).ravel(order="C").tolist(),  # row = cell, the n_out * 2**D outputs fastest
                {"lookup_mode": ["exact"], "is_diff_in": [False], "is_diff_out": [False]},
            )
        return self._symbolic_table

    # --------------------------------------------------------------------------------- partial evaluation

    def fix(self, name: str, x: float) -> MultilinearKernel:
        """The kernel with coordinate ``name`` fixed at ``x`` (clamped to its axis): a kernel on the other
        axes, equal to this one evaluated at ``x`` (to rounding).  At least one axis must remain."""
        if name not in self.names:
            raise ValueError(f"no axis {name!r} (axes: {', '.join(self.names)})")
        if self.ndim == 1:
            raise ValueError("cannot fix the only axis of a kernel")
        d = self.names.index(name)
        i, s = self._cells[d].locate(float(x))
        at = [slice(None)] * self._coef.ndim
        at[1 + self.ndim + d] = int(i)  # the cell along axis d ...
        at[1 + d] = 0  # ... its coefficients without s_d, and
        lo = self._coef[tuple(at)]
        at[1 + d] = 1  # those with s_d
        coef = self._coef[tuple(at)] * float(s)  # basic indexing: views, and one new array
        coef += lo
        keep = [k for k in range(self.ndim) if k != d]
        return MultilinearKernel._from_coefficients(
            [self._cells[k] for k in keep], coef, tuple(self.names[k] for k in keep)
        )


class _AxisCells:
    """Cell lookup on one ascending axis, for NumPy arrays and CasADi scalars alike."""

    def __init__(self, nodes: np.ndarray):
        self.nodes = nodes
        self.lo, self.hi = float(nodes[0]), float(nodes[-1])
        self.n = nodes.size
        self.h = float(nodes[1] - nodes[0])
        # Exactly uniform (1-degree, 3-hourly grids): cells by arithmetic; else (ln p) by comparisons.
        self.uniform = bool(np.array_equal(nodes, nodes[0] + self.h * np.arange(self.n)))
        # Multiplying by 1/h is exact (and in NumPy twice as fast as dividing) when h is a power of 2.
        self.inv_h = 1.0 / self.h if math.frexp(self.h)[0] == 0.5 else None
        self.widths = np.diff(nodes)
        # On an uneven axis each comparison passed adds a step to the cell's lower node and width.  When every
        # partial sum lands exactly on the next node and width (so s is exactly 0 or 1 on the nodes; true when
        # neighbours lie within a factor 2, as for ln p), those two SX multiply-adds suffice; else select.
        self.lower_steps, self.width_steps = np.diff(nodes[:-1]), np.diff(self.widths)
        self.exact_steps = bool(
            np.array_equal(nodes[:-2] + self.lower_steps, nodes[1:-1])
            and np.array_equal(self.widths[:-1] + self.width_steps, self.widths[1:])
        )

    def locate(self, x):
        """(cell index as a float, local coordinate in [0, 1]) of ``x``, clamped to the axis first."""
        x = ops.clip(x, self.lo, self.hi)
        if self.uniform:
            u = (x - self.lo) * self.inv_h if self.inv_h is not None else (x - self.lo) / self.h
            i = ops.fmin(ops.floor(u), self.n - 2)  # u >= 0 after the clamp; the last node ends the last cell
            return i, u - i
        # i = the number of interior nodes at or below x; the cell's lower node and width by the same tests.
        i, lower, width = 0.0, self.lo, float(self.widths[0])
        for k in range(1, self.n - 1):
            above = x >= float(self.nodes[k])
            i = i + above
            if self.exact_steps:
                lower = lower + above * float(self.lower_steps[k - 1])
                width = width + above * float(self.width_steps[k - 1])
            else:
                lower = ops.where(above, float(self.nodes[k]), lower)
                width = ops.where(above, float(self.widths[k]), width)
        return i, (x - lower) / width


def _scale_exponents(values: np.ndarray, ndim: int) -> list[int]:
    """Per output q, k_q such that the 2**ndim-term sums of values[q] * 2**k_q stay below 2**_MAX_COEF_LOG2."""
    ks = []
    for q in range(values.shape[0]):
        vmax = float(np.max(np.abs(values[q])))
        e = int(np.frexp(vmax)[1]) if vmax > 0.0 else 0  # vmax < 2**e
        ks.append(_MAX_COEF_LOG2 - ndim - e)
    return ks


def _coefficients(values: np.ndarray) -> np.ndarray:
    """Multilinear coefficients per cell of node values (n_out, n_0, ..., n_{D-1}): an array (n_out, 2, ...,
    2, *cells) whose entry [q, a_0, ..., a_{D-1}, i_0, ...] multiplies prod_d s_d**a_d in cell (i_0, ...)."""
    n_out, *nodes = values.shape
    ndim = len(nodes)
    n_cells = tuple(n - 1 for n in nodes)
    corners = np.empty((n_out,) + (2,) * ndim + n_cells)  # corner bit d = the upper node along axis d
    for c in itertools.product((0, 1), repeat=ndim):
        block = tuple(slice(b, b + n) for b, n in zip(c, n_cells, strict=True))  # the nodes at corner c of each cell
        corners[(slice(None), *c)] = values[(slice(None), *block)]
    coef = corners
    for d in range(ndim):  # along each corner axis: (v0, v1) -> (v0, v1 - v0)
        lo, hi = np.take(coef, 0, axis=1 + d), np.take(coef, 1, axis=1 + d)
        coef = np.stack([lo, hi - lo], axis=1 + d)
    return coef


def _horner(coefs: list, s: list, symbolic: bool) -> tuple[Any, list]:
    """Value (and, symbolically, the gradient over the axes) of ``sum_a coefs[a] prod_d s[d]**bit_d(a)``, where
    the bit of axis 0 is the most significant bit of ``a``: Horner's rule, the last axis first.  In NumPy the
    coefficient arrays are the kernel's own gathers and are overwritten (no temporaries)."""
    values, grads = list(coefs), [[] for _ in coefs]
    for d in range(len(s) - 1, -1, -1):  # pair the coefficients that differ in the bit of axis d
        lo, hi, sd = values[0::2], values[1::2], s[d]
        if symbolic:
            values = [a + sd * b for a, b in zip(lo, hi, strict=True)]
            grads = [
                [b, *(ga + sd * gb for ga, gb in zip(grads[2 * j], grads[2 * j + 1], strict=True))]
                for j, b in enumerate(hi)
            ]
        else:
            values = [_add_scaled_into(b, sd, a) for a, b in zip(lo, hi, strict=True)]
    return values[0], grads[0]


def _add_scaled_into(b: np.ndarray, s: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``a + s * b``, computed in ``b``'s memory."""
    b *= s
    b += a
    return b
