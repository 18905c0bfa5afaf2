"""One formula, two backends.

The physics and measurement models are written once against this module.  Each function dispatches on its
arguments: CasADi symbols (SX, MX, DM) go to ``casadi``, everything else to NumPy, so the same code evaluates
vectorised arrays and builds the NLP graph.  Vectors are tuples of components ``(x, y, z)`` so that NumPy
broadcasting and CasADi scalars behave alike.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

_CA_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*args) -> bool:
    """True when any argument is a CasADi object."""
    return any(isinstance(a, _CA_TYPES) for a in args)


def _unary(np_fn, ca_fn):
    def fn(x):
        return ca_fn(x) if isinstance(x, _CA_TYPES) else np_fn(x)

    fn.__name__ = np_fn.__name__
    return fn


sin = _unary(np.sin, ca.sin)
cos = _unary(np.cos, ca.cos)
tan = _unary(np.tan, ca.tan)
arcsin = _unary(np.arcsin, ca.asin)
arccos = _unary(np.arccos, ca.acos)
arctan = _unary(np.arctan, ca.atan)
sqrt = _unary(np.sqrt, ca.sqrt)
exp = _unary(np.exp, ca.exp)
log = _unary(np.log, ca.log)
tanh = _unary(np.tanh, ca.tanh)
fabs = _unary(np.abs, ca.fabs)
floor = _unary(np.floor, ca.floor)  # derivative 0: cell indices, and the weather kernel's derivative stop


def arctan2(y, x):
    return ca.atan2(y, x) if is_symbolic(y, x) else np.arctan2(y, x)


def fmin(a, b):
    return ca.fmin(a, b) if is_symbolic(a, b) else np.minimum(a, b)


def fmax(a, b):
    return ca.fmax(a, b) if is_symbolic(a, b) else np.maximum(a, b)


def clip(x, lo: float, hi: float):
    """``x`` limited to [lo, hi]; the derivative is zero outside."""
    return ca.fmin(ca.fmax(x, lo), hi) if is_symbolic(x) else np.clip(x, lo, hi)


def where(cond, a, b):
    """Elementwise select.  In CasADi this is ``if_else``: use it only where the branch does not break a
    derivative the solver needs (e.g. picking a table segment whose pieces join smoothly)."""
    return ca.if_else(cond, a, b) if is_symbolic(cond, a, b) else np.where(cond, a, b)


def sigmoid(x):
    """Logistic function, smooth in both backends."""
    return 0.5 * (1.0 + tanh(0.5 * x))


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def norm(a):
    return sqrt(dot(a, a))


def scale(k, a):
    return (k * a[0], k * a[1], k * a[2])
