"""The ``method="smooth"`` weather interpolant: a C2 tensor-product cubic B-spline through every node.

A different function from the multilinear kernel (:mod:`mh370nlp.core.multilinear`): smooth across cell faces,
with curvature, for solvers that want second derivatives.  Built as a CasADi function of the stacked axis
coordinates; numeric evaluation goes through the same function.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def bspline_function(axes: list[np.ndarray], values: np.ndarray) -> ca.Function:
    """Tensor-product not-a-knot cubic B-spline through every node, as a CasADi function of the stacked axes.

    This is the spline ``ca.interpolant(..., "bspline", ...)`` fits, but ``ca.interpolant`` solves one large
    sparse system for all coefficients (minutes for the shipped 29k-node grid).  The tensor-product
    structure lets us fit axis by axis with 1-D solves (milliseconds) and hand the coefficients to
    ``ca.Function.bspline``.
    """
    from scipy.interpolate import make_interp_spline  # here: a cost to every process (docs/performance.md)

    coeffs, knots, degree = values, [], []
    for ax, grid in enumerate(axes):
        k = min(3, grid.size - 1)  # an axis with fewer than 4 nodes gets the highest degree it supports
        spline = make_interp_spline(grid, coeffs, k=k, axis=ax + 1)
        coeffs = np.moveaxis(spline.c, 0, ax + 1)
        knots.append([float(x) for x in spline.t])
        degree.append(k)
    spline_fn = ca.Function.bspline("weather_spline", knots, coeffs.ravel(order="F").tolist(), degree, 3, {})
    # The BSpline node has no SX evaluation; an MX wrapper that is never inlined becomes a call node in SX.
    x = ca.MX.sym("x", len(axes))
    return ca.Function("weather_table", [x], [spline_fn(x)], {"never_inline": True})
