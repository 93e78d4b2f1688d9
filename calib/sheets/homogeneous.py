r"""The words of the homogeneous method's derivation (eqs. 1-9), by step.

Keys: ``"1"``, ``"2"`` (build P), ``"2-solve"``, ``"2-degenerate"`` (a
planar rig's singular values), ``"3"``, ``"5"`` - ``"9"``, ``"translation"``,
``"checks"`` and ``"rms"`` (both shared with the m34 method).
"""

from __future__ import annotations

from ..derivation import Line, Sheet

__all__ = ["SHEET", "CHECKS", "RMS"]

TYPO_NOTE = (
    "The lecture's first listing of eq. (2) ends with the row (0^T 0^T -v_n P_n^T): a typo. "
    "Every v-row is (0^T P_i^T -v_i P_i^T), as the full listing on the next slide shows."
)

# Shared with the m34 method: the checks of a decomposition and the reprojection by M.
CHECKS = Line(
    "",
    "Checks: R is a rotation, and K [R | t] reproduces the scaled M",
    r"\max|R^T R - I|,\quad \det R,\quad \frac{\max|K[R\,|\,t] - sM|}{\max|sM|}",
)
RMS = Line(
    "1",
    "Reprojection by M and the RMS error",
    r"\mathrm{RMS} = \sqrt{\tfrac{1}{n}\sum_i \left\|(u_i, v_i) - \left("
    r"\tfrac{\mathbf{m}_1\cdot\mathbf{P}_i}{\mathbf{m}_3\cdot\mathbf{P}_i}, "
    r"\tfrac{\mathbf{m}_2\cdot\mathbf{P}_i}{\mathbf{m}_3\cdot\mathbf{P}_i}\right)\right\|^2}",
)

_SOLVE_TITLE = "Unit m minimising |P m|^2: the right singular vector of the smallest singular value"
_SOLVE_LATEX = (
    r"\min_{|\mathbf{m}|=1}|\mathcal{P}\mathbf{m}|^2\ \Rightarrow\ "
    r"\mathbf{m} = \mathbf{v}_{12},\quad \mathcal{P} = U\Sigma V^T"
)

SHEET = Sheet(
    {
        "1": Line(
            "1",
            "Projection: each point gives two equations",
            r"u = \frac{\mathbf{m}_1\cdot\mathbf{P}}{\mathbf{m}_3\cdot\mathbf{P}},\quad "
            r"v = \frac{\mathbf{m}_2\cdot\mathbf{P}}{\mathbf{m}_3\cdot\mathbf{P}}\ \Rightarrow\ "
            r"(\mathbf{m}_1 - u_i\mathbf{m}_3)\cdot\mathbf{P}_i = 0,\ "
            r"(\mathbf{m}_2 - v_i\mathbf{m}_3)\cdot\mathbf{P}_i = 0",
        ),
        "2": Line(
            "2",
            "Stack them: the {rows} x 12 system P m = 0",
            r"\begin{pmatrix}\mathbf{P}_1^T & \mathbf{0}^T & -u_1\mathbf{P}_1^T\\ "
            r"\mathbf{0}^T & \mathbf{P}_1^T & -v_1\mathbf{P}_1^T\\ \vdots & \vdots & \vdots\\ "
            r"\mathbf{P}_n^T & \mathbf{0}^T & -u_n\mathbf{P}_n^T\\ "
            r"\mathbf{0}^T & \mathbf{P}_n^T & -v_n\mathbf{P}_n^T\end{pmatrix}"
            r"\begin{pmatrix}\mathbf{m}_1\\ \mathbf{m}_2\\ \mathbf{m}_3\end{pmatrix} = \mathbf{0}",
            TYPO_NOTE,
        ),
        "2-solve": Line(
            "2",
            _SOLVE_TITLE,
            _SOLVE_LATEX,
            "The smallest singular value is |P m|: zero for exact data, the noise level otherwise. "
            "A second one near zero would mean m is not unique.",
        ),
        "2-degenerate": Line(
            "2",
            _SOLVE_TITLE,
            _SOLVE_LATEX,
            "The rig does not fix m. The singular values are those of P in Hartley's frame (the "
            "units of X and u, v drop out), relative to the largest: for a planar rig the plane's "
            "equation n.X = d placed in the block of m1, of m2 or of m3 solves P m = 0 exactly, "
            "whatever the camera, so three of them collapse to zero (with exact data the camera's "
            "own m is a fourth).",
        ),
        "3": Line(
            "3",
            "Write M = (A b); rho (A b) = K (R t)",
            r"\mathcal{M} = (\mathcal{A}\;\mathbf{b}),\quad "
            r"\rho(\mathcal{A}\;\mathbf{b}) = \mathcal{K}(\mathcal{R}\;\mathbf{t})",
        ),
        "5": Line(
            "5",
            "Scale, third row of R and the principal point",
            r"\rho = \epsilon/|\mathbf{a}_3|,\ \mathbf{r}_3 = \rho\mathbf{a}_3,\ "
            r"u_0 = \rho^2(\mathbf{a}_1\cdot\mathbf{a}_3),\ "
            r"v_0 = \rho^2(\mathbf{a}_2\cdot\mathbf{a}_3)",
        ),
        "6": Line(
            "6",
            "Cross products with a3 remove u0 and v0",
            r"\rho^2(\mathbf{a}_1\times\mathbf{a}_3) = "
            r"-\alpha\mathbf{r}_2 - \alpha\cot\theta\,\mathbf{r}_1,"
            r"\quad \rho^2(\mathbf{a}_2\times\mathbf{a}_3) = \frac{\beta}{\sin\theta}\mathbf{r}_1",
        ),
        "7": Line(
            "7",
            "Their norms",
            r"\rho^2|\mathbf{a}_1\times\mathbf{a}_3| = \frac{|\alpha|}{\sin\theta},\quad "
            r"\rho^2|\mathbf{a}_2\times\mathbf{a}_3| = \frac{|\beta|}{\sin\theta}",
        ),
        "8": Line(
            "8",
            "Skew angle and focal lengths",
            r"\cos\theta = -\frac{(\mathbf{a}_1\times\mathbf{a}_3)"
            r"\cdot(\mathbf{a}_2\times\mathbf{a}_3)}"
            r"{|\mathbf{a}_1\times\mathbf{a}_3|\,|\mathbf{a}_2\times\mathbf{a}_3|},\ "
            r"\alpha = \rho^2|\mathbf{a}_1\times\mathbf{a}_3|\sin\theta,\ "
            r"\beta = \rho^2|\mathbf{a}_2\times\mathbf{a}_3|\sin\theta",
        ),
        "9": Line(
            "9",
            "First two rows of R",
            r"\mathbf{r}_1 = \frac{\mathbf{a}_2\times\mathbf{a}_3}"
            r"{|\mathbf{a}_2\times\mathbf{a}_3|},\quad "
            r"\mathbf{r}_2 = \mathbf{r}_3\times\mathbf{r}_1",
        ),
        "translation": Line(
            "",
            "Translation (after eq. 9)",
            r"\mathcal{K}\mathbf{t} = \rho\mathbf{b}\ \Rightarrow\ "
            r"\mathbf{t} = \rho\mathcal{K}^{-1}\mathbf{b}",
        ),
        "checks": CHECKS,
        "rms": RMS,
    }
)
