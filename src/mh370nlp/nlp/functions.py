"""The CasADi functions the transcription is built from: an RK4 interval and the Gauss-Newton Hessian."""

from __future__ import annotations

import casadi as ca

from ..models.integrate import rk4


def rk4_function(name, rates, nx: int, nq: int, weather, nsub: int, names, options) -> ca.Function:
    """An SX function (state, parameters, t0, h) -> state after ``nsub`` RK4 steps of ``rates``.

    One step is written out with Python's operators; the ``nsub`` steps are that step's SX function called on
    SX arguments, which CasADi expands in C++ into the same expression graph (about half the build time)."""
    x, q = ca.SX.sym(names[0], nx), ca.SX.sym(names[1], nq)
    t0, h = ca.SX.sym("t0"), ca.SX.sym("h")
    ql = [q[i] for i in range(nq)]
    x1 = rk4(lambda t, xs: rates(t, xs, ql, weather), t0, [x[i] for i in range(nx)], h, 1)
    step = ca.Function(f"{name}_step", [x, q, t0, h], [ca.vertcat(*x1)])
    xn = x
    for i in range(nsub):
        xn = step(xn, q, t0 + i * h, h)
    return ca.Function(name, [x, q, t0, h], [xn], [names[0], names[1], "t0", "h"], [names[2]], options)


def gauss_newton_hessian(w, residuals, n_constraints: int) -> ca.Function:
    """Generalised Gauss-Newton: the Lagrangian's Hessian replaced by lam_f * 2 J^T J of the residuals; the
    constraints' curvature is left out, as in Bock's shooting methods."""
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_constraints)
    jr = ca.jacobian(residuals, w)
    hess = ca.triu(2.0 * lam_f * ca.mtimes(jr.T, jr))
    return ca.Function(
        "nlp_hess_l",
        [w, ca.MX.sym("p", 0), lam_f, lam_g],
        [hess],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )
