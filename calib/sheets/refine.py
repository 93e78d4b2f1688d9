"""The refine method's words: titles, formulas and standing notes, by step.

The arithmetic (:mod:`calib.methods.refine`) emits ``SHEET.step(key, values)``.
"""

from __future__ import annotations

from ..derivation import Line, Sheet

__all__ = ["SHEET", "KAPPA_START", "KAPPA_START_DEFAULT"]

SHEET = Sheet(
    {
        "start": Line(
            "",
            "Start from the {start} method's linear estimate",
            r"\mathbf{x}_0 = (\alpha, \beta, \theta, u_0, v_0, \mathbf{w}, \mathbf{t}, \kappa_1, "
            r"\dots, \kappa_q)_{\mathrm{linear}}",
            "R is replaced by the nearest rotation and written as a rotation vector "
            "w = (rx, ry, rz); kappa starts at {kappa_start}.",
        ),
        "17": Line(
            "17",
            "The model: the pinhole point, pulled towards the principal point by lambda",
            r"\mathbf{p} = \mathbf{c} + K_2\,\mathbf{m},\quad \mathbf{m}\,\lambda(|\mathbf{m}|^2) "
            r"= \left(\tfrac{x_c}{z_c}, \tfrac{y_c}{z_c}\right),\quad \lambda = 1 + "
            r"\sum_{p=1}^{q}\kappa_p d^{2p},\quad d^2 = |\mathbf{m}|^2 = \tfrac{u^2}{\alpha^2} + "
            r"\tfrac{v^2}{\beta^2} + \tfrac{2uv\cos\theta}{\alpha\beta}",
            "d^2 is eq. (18) of the observed point, written in m = K2^-1 (p - c); c = (u0, v0) "
            "moves with the principal point. Fixing theta means no skew (theta = 90 deg).",
        ),
        "lm": Line(
            "",
            "Nonlinear least squares on the reprojection error in pixels",
            r"\min_{\mathbf{x}}\ \tfrac12\sum_i |\mathbf{p}_i - "
            r"\hat{\mathbf{p}}_i(\mathbf{x})|^2,\quad (J^TJ + \mu D^TD)\,\delta = -J^T\mathbf{r}",
            "scipy.optimize.least_squares, Levenberg-Marquardt (MINPACK's lmder, columns of J "
            "scaled by their norms), with the model's analytic Jacobian by the chain rule through "
            "projection and distortion (implicit differentiation of m lambda(|m|^2) = n). "
            "cost = sum |r|^2 / 2 at the start and at each accepted step, RMS = sqrt(2 cost / n).",
        ),
        "robust": Line(  # the "lm" step's note under a robust loss
            "",
            "",
            r"\min_{\mathbf{x}}\ \tfrac{s^2}{2}\sum_j \rho\!\left(r_j^2 / s^2\right)",
            "Robust loss {loss} with scale s = {loss_scale_px:g} px: scipy.optimize.least_squares "
            "(trust-region reflective, x_scale='jac', analytic Jacobian) minimises "
            "s^2/2 sum rho(r_j^2 / s^2) over the pixel coordinates; the costs listed are the plain "
            "sum |r|^2 / 2 of each iterate (the robust cost is the one that decreases), "
            "RMS = sqrt(2 cost / n).",
        ),
        "down_weighted": Line(
            "",
            "The points the robust loss down-weighted",
            r"w_j = \rho'\!\left(r_j^2 / s^2\right) < \rho'(1)",
            "A point's weight is the smaller of its two coordinates' (u, v); listed are the points "
            "with a coordinate beyond s, lowest weight first: the suspects of a swapped or "
            "mistyped correspondence.",
        ),
        "circles": Line(
            "",
            "Round dots: the model is the centroid of each projected dot, "
            "not the projection of its center",
            r"\hat{\mathbf{p}}_i = \frac{1}{|P(D_i)|}\int_{P(D_i)} \mathbf{p}\,dA,\quad D_i = "
            r"\{\mathbf{C}_i + s\mathbf{a}_i + t\mathbf{b}_i : s^2 + t^2 \le r^2\}",
            "A detector measures the area centroid of each dot's image, which perspective and "
            "distortion move off the image of its center (Heikkila 2000); the centroid comes from "
            "the projected rim by Green's theorem (32 rim points) and its Jacobian by the chain "
            "rule through this model's.",
        ),
        "covariance": Line(
            "",
            "The covariance from the Jacobian at the optimum",
            r"\Sigma = s^2 (J^TJ)^{-1},\quad s^2 = \frac{\sum_i |\mathbf{r}_i|^2}{2n - p}",
            "To first order, for independent Gaussian pixel noise of the estimated size s; "
            "J is the Jacobian of the free parameters (p of them), "
            "its rank says whether each is determined.",
        ),
        "sigma": Line(
            "",
            "One standard deviation per free parameter",
            r"\sigma_j = \sqrt{\Sigma_{jj}}",
            "Beside each free parameter's estimate (theta also in degrees).",
        ),
        "rms": Line(
            "",
            "Reprojection with distortion and the RMS error",
            r"\mathrm{RMS} = \sqrt{\tfrac{1}{n}\sum_i |\mathbf{p}_i - \hat{\mathbf{p}}_i|^2}",
        ),
    }
)

# Where kappa starts ("start" note), by start method; the linear methods have no kappa.
KAPPA_START = {"radial": "the radial method's values"}
KAPPA_START_DEFAULT = "0"
