"""The likelihood of a trajectory, vectorised: chi^2 of the residuals over sigma, for many trajectories at once.

The residuals are those of the optimum's covariance (:func:`mh370nlp.nlp.covariance.likelihood_residuals`): the
BTO residuals over sigma_BTO at every fitted arc, and under the joint objective ``"bto+bfo"`` the BFO residuals
over sigma_BFO.  The BFO bias is an unknown constant with a Gaussian prior (mean and sigma from the problem's
[satellite] section); the BFO prediction is the bias plus terms free of it, so the likelihood integrated over
the bias is ``exp(-chi2_min / 2)`` times a constant the same for every trajectory, where ``chi2_min`` is chi^2
at the bias that minimises it (a closed form).  That ``chi2_min`` is what :meth:`Likelihood.chi2` returns.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...nlp.covariance import likelihood_residuals, residual_layout


class Likelihood:
    """chi^2 of the fitted observations of a :class:`~mh370nlp.nlp.solver.FitSetup` (see the module doc)."""

    def __init__(self, setup):
        self.residuals = likelihood_residuals(setup.residuals)
        self.layout = residual_layout(self.residuals)
        self.fits_bfo = self.residuals.fits_bfo
        self.bias_prior_hz = self.residuals.bfo_bias_prior_hz
        bfo = [1.0 / o.sigma_bfo_hz for kind, o in self.layout if kind == "bfo"]
        self._a = np.array(bfo)  # d(residual)/d(bias) of each BFO residual
        self._curv = float(self._a @ self._a) + 1.0 / self.residuals.bfo_bias_sigma_hz**2 if self.fits_bfo else 0.0

    @property
    def description(self) -> str:
        return "BTO/sigma_BTO" + (", BFO/sigma_BFO (bias marginalised over its prior)" if self.fits_bfo else "")

    def chi2(self, points: Sequence) -> np.ndarray:
        """chi^2 of trajectories whose point at each observation of the fit is ``points[i]``
        (:class:`~mh370nlp.nlp.objective.Point` of NumPy arrays, one trajectory per element), with the BFO bias
        at its best value given its prior."""
        r = self.residuals(points, self.bias_prior_hz)
        n = np.broadcast(*[np.asarray(v) for v in r]).shape
        total = np.zeros(n)
        bfo = []
        for (kind, _), v in zip(self.layout, r, strict=True):
            if kind == "bto":
                total = total + np.asarray(v) ** 2
            elif kind == "bfo":
                bfo.append(np.asarray(v))
        if self.fits_bfo and bfo:
            rb = np.stack(np.broadcast_arrays(*bfo), axis=-1)  # (n, m) at the prior bias; the prior residual is 0
            total = total + np.sum(rb * rb, axis=-1) - (rb @ self._a) ** 2 / self._curv
        return total
