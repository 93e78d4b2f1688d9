"""The radial method's words (eqs. 17-28): titles, formulas and standing notes, by step.

The arithmetic (:mod:`calib.methods.radial`, :mod:`calib.decompose_radial`)
emits ``SHEET.step(key, values)``; a key is the equation number where the
step has one of its own.
"""

from __future__ import annotations

from ..derivation import Line, Sheet

__all__ = ["SHEET", "NORMALIZATION_NOTE", "SIGN_NOTE", "SIGN_UNRESOLVED_NOTE"]

_C = r"\mathbf{c}"
_P = r"\mathbf{P}"
_M1P, _M2P = r"\mathbf{m}_1\cdot\mathbf{P}", r"\mathbf{m}_2\cdot\mathbf{P}"
_A1, _A2 = r"\mathbf{a}_1", r"\mathbf{a}_2"

SHEET = Sheet(
    {
        "center-given": Line("", "Distortion center: given", _C + r" = (c_u, c_v)"),
        "center-image": Line(
            "", "Distortion center: the image center (W/2, H/2)", _C + r" = (W/2,\ H/2)"
        ),
        "center-linear": Line(
            "5",
            "Distortion center: (u0, v0) of the homogeneous linear estimate",
            _C + r" = (u_0, v_0) = \rho^2(\mathbf{a}_1\cdot\mathbf{a}_3,\ "
            r"\mathbf{a}_2\cdot\mathbf{a}_3)",
            "The linear method ignores distortion, so its principal point is itself biased by it.",
        ),
        "19": Line(
            "19",
            "Radial alignment: lambda scales (u, v) alike, so the observed point is on the line "
            "from the center through the ideal one",
            r"\lambda\begin{pmatrix}u\\ v\end{pmatrix} = \begin{pmatrix}\frac{"
            + _M1P
            + r"}{\mathbf{m}_3\cdot"
            + _P
            + r"}\\ \frac{"
            + _M2P
            + r"}{\mathbf{m}_3\cdot"
            + _P
            + r"}\end{pmatrix}\ \Rightarrow\ v("
            + _M1P
            + r") - u("
            + _M2P
            + ") = 0",
            "(u, v) are measured from the distortion center (eq. 17 takes u0 = v0 = 0 there).",
        ),
        "20": Line(
            "20",
            "Stack them: the {n} x 8 system Q n = 0",
            r"\mathcal{Q} = \begin{pmatrix}v_1\mathbf{P}_1^T & -u_1\mathbf{P}_1^T\\ "
            r"\vdots & \vdots\\ v_n\mathbf{P}_n^T & -u_n\mathbf{P}_n^T\end{pmatrix},\quad "
            r"\mathbf{n} = \begin{pmatrix}\mathbf{m}_1\\ \mathbf{m}_2\end{pmatrix}",
        ),
        "20-solve": Line(
            "20",
            "Unit n = (m1, m2) minimising |Q n|: "
            "the right singular vector of the smallest singular value",
            r"\min_{|\mathbf{n}|=1}|\mathcal{Q}\mathbf{n}|^2,\quad \mathbf{n} = \mathbf{v}_8,\quad "
            r"\mathcal{Q} = U\Sigma V^T",
            "The smallest singular value is |Q n|: zero for exact data. A second one near zero "
            "would mean the rig does not fix m1, m2 (e.g. a planar rig).",
        ),
        "21": Line(
            "21",
            "Write m1 = (a1, b1), m2 = (a2, b2); like eq. (3), with u0 = v0 = 0 at the center",
            r"\rho\begin{pmatrix}"
            + _A1
            + "^T\\\\ "
            + _A2
            + r"^T\end{pmatrix} = \begin{pmatrix}\alpha\mathbf{r}_1^T - "
            r"\alpha\cot\theta\,\mathbf{r}_2^T + u_0\mathbf{r}_3^T\\ "
            r"\frac{\beta}{\sin\theta}\mathbf{r}_2^T + v_0\mathbf{r}_3^T\end{pmatrix}",
            "u0 = v0 = 0 because the pixels are measured from the distortion center, which the "
            "lecture's model takes as the principal point.",
        ),
        "22": Line(
            "22",
            "Aspect ratio and skew from the norms and the dot product",
            r"\frac{\beta}{\alpha} = \frac{|"
            + _A2
            + r"|}{|"
            + _A1
            + r"|},\quad \cos\theta = -\frac{"
            + _A1
            + r"\cdot"
            + _A2
            + r"}{|"
            + _A1
            + r"|\,|"
            + _A2
            + r"|}",
        ),
        "23": Line(
            "23",
            "Focal lengths up to the unknown scale rho (|r2| = 1)",
            r"\alpha = \epsilon\rho|"
            + _A1
            + r"|\sin\theta,\quad \beta = \epsilon\rho|"
            + _A2
            + r"|\sin\theta,\quad \epsilon = \mp 1",
            "rho (the scale of m1, m2) is not fixed by eq. (20); the nonlinear stage finds it.",
        ),
        "24": Line(
            "24",
            "r1, r2 for both signs of epsilon; r3 = r1 x r2",
            r"\mathbf{r}_1 = \frac{\epsilon}{\sin\theta}\left(\frac{"
            + _A1
            + r"}{|"
            + _A1
            + r"|} + \frac{\cos\theta}{|"
            + _A2
            + r"|}"
            + _A2
            + r"\right),\quad \mathbf{r}_2 = \frac{\epsilon}{|"
            + _A2
            + r"|}"
            + _A2
            + r",\quad \mathbf{r}_3 = \mathbf{r}_1\times\mathbf{r}_2",
            "r3 is the same for both signs: "
            "the two candidates differ by a turn of pi about the optical axis.",
        ),
        "25": Line(
            "25",
            "Two of the translations from b = (b1, b2)",
            r"\begin{pmatrix}\alpha t_x - \alpha\cot\theta\,t_y\\ "
            r"\frac{\beta}{\sin\theta}t_y\end{pmatrix} = \rho\begin{pmatrix}b_1\\ b_2\end{pmatrix}",
        ),
        "26": Line(
            "26",
            "t_x and t_y for both signs of epsilon",
            r"t_x = \frac{\epsilon}{\sin\theta}\left(\frac{b_1}{|"
            + _A1
            + r"|} + \frac{b_2\cos\theta}{|"
            + _A2
            + r"|}\right),\quad t_y = \frac{\epsilon b_2}{|"
            + _A2
            + r"|}",
        ),
        "sign": Line(
            "",
            "The twofold ambiguity: the sign epsilon for which lambda > 0",
            r"\epsilon = \operatorname{sign}\sum_i\left(u_i\,\mathbf{m}_1\cdot\mathbf{P}_i + v_i\,"
            r"\mathbf{m}_2\cdot\mathbf{P}_i\right)",
        ),
        "27": Line(
            "27",
            "Start: with kappa = 0, eq. (27) is linear in rho and t_z",
            r"(\mathbf{m}_1 - \lambda u\,\mathbf{m}_3)\cdot"
            + _P
            + r" = 0,\ (\mathbf{m}_2 - \lambda v\,"
            r"\mathbf{m}_3)\cdot" + _P + r" = 0,\quad \rho\,\mathbf{m}_3^T = (\mathbf{r}_3^T\ t_z)",
            "The rho here is the scale of the unit n of eq. (20).",
        ),
        "28": Line(
            "28",
            "Nonlinear least squares for rho, t_z and kappa_1..kappa_{q}, d^2 from eq. (28)",
            r"d^2 = \frac{1}{\rho^2}\frac{|u"
            + _A2
            + r" - v"
            + _A1
            + r"|^2}{|"
            + _A1
            + r"\times"
            + _A2
            + r"|^2},\quad \min_{\rho, t_z, \kappa}\sum_i\left\|\lambda(d_i^2)\begin{pmatrix}u_i\\ "
            r"v_i\end{pmatrix} - \frac{\rho}{\mathbf{r}_3\cdot\mathbf{P}_i + t_z}"
            r"\begin{pmatrix}\mathbf{m}_1\cdot\mathbf{P}_i\\ "
            r"\mathbf{m}_2\cdot\mathbf{P}_i\end{pmatrix}\right\|^2",
            "Eq. (27) divided by m3 . P, so the residual is the gap, in pixels, between the "
            "undistorted observation lambda (u, v) and the pinhole projection; "
            "scipy.optimize.least_squares (Levenberg-Marquardt, MINPACK's, "
            "the columns of J scaled) searches over rho, t_z and kappa from eq. (27)'s start "
            "with the Jacobian written out. rho is the lecture's epsilon rho, made positive.",
        ),
        "checks": Line(
            "",
            "Checks: the camera reproduces m1, m2 up to scale",
            r"\frac{\max|\epsilon\rho(\mathbf{m}_1; \mathbf{m}_2) - K_c[R\,|\,t]_{1:2}|}"
            r"{\max|K_c[R\,|\,t]_{1:2}|}",
        ),
        "17": Line(
            "17",
            "Reprojection by the full model (distortion included) and the RMS error",
            r"\mathrm{RMS} = \sqrt{\tfrac{1}{n}\sum_i\|(u_i, v_i) - \mathbf{p}_i\|^2},\quad "
            r"\mathbf{p} = " + _C + r" + \frac{1}{\lambda}\,(\text{pinhole} - " + _C + ")",
        ),
    }
)

# Added to the Hartley normalization step (calib.normalization.normalization_step) when normalize is
# on.
NORMALIZATION_NOTE = (
    "Here the pixels are only scaled, about the distortion center: a translation would break "
    "eq. (19). The scale multiplies Q by s and leaves its condition as it is; "
    "the gain is the rig's."
)

# The note of the "sign" step; filled with S, epsilon, the points agreeing and their number.
SIGN_NOTE = (
    "S = sum_i (u_i m1.P_i + v_i m2.P_i) = {S:+.4g}, so epsilon = {epsilon:+d}: then the ideal "
    "point rho (m1.P, m2.P) / z lies on the observed point's side of the center "
    "(lambda > 0, z > 0) for {agree} of {n} points. epsilon = {other:+d} satisfies eq. (20) "
    "equally well: it is the same camera turned by pi about its optical axis "
    "(r1, r2, t_x, t_y change sign, r3 does not), whose image is the point reflection of this "
    "one, so it would need lambda close to -1"
)
SIGN_UNRESOLVED_NOTE = "no points given: epsilon = +1 taken (the sign is not resolved)"
