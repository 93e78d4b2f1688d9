"""Zhang's method's words: titles, formulas and standing notes, by step.

The arithmetic (:mod:`calib.methods.zhang`, :mod:`calib.methods.board_refine`) emits
``SHEET.step(key, values)``. Equation numbers are those of Zhang's paper (Z. Zhang, "A
flexible new technique for camera calibration", IEEE PAMI 22(11), 2000), written "Z2" for
its eq. (2), since the lecture's own equations are about a 3D rig.
"""

from __future__ import annotations

from ..derivation import Line, Sheet

__all__ = ["SHEET", "ONE_VIEW", "PARALLEL_VIEWS", "ZERO_SKEW_NOTE"]

SHEET = Sheet(
    {
        "board": Line(
            "",
            "A flat board in {n_views} poses: {n_points} points each, Z = 0 on the board",
            r"s\,\tilde{\mathbf{p}} = K\,[\mathbf{r}_1\ \mathbf{r}_2\ \mathbf{r}_3\ \mathbf{t}]"
            r"\,(X, Y, 0, 1)^T = K\,[\mathbf{r}_1\ \mathbf{r}_2\ \mathbf{t}]\,(X, Y, 1)^T",
            "The board's plane is Z = 0 in its own frame, so r3 drops out: each view is a "
            "plane-to-image homography H = K [r1 r2 t], known only up to scale.",
        ),
        "Z2": Line(
            "Z2",
            "View {view}: the homography H by the normalized DLT ({rows} x 9 system, SVD)",
            r"\begin{bmatrix} X & Y & 1 & 0 & 0 & 0 & -uX & -uY & -u \\ 0 & 0 & 0 & X & Y & 1 & "
            r"-vX & -vY & -v \end{bmatrix}\mathbf{h} = 0,\quad H = T_p^{-1} H' T_b",
            "The same shape as the lecture's eq. (2), with 9 unknowns instead of 12: the last "
            "right singular vector of the system in Hartley's frames (T_b for the board, T_p for "
            "the pixels), mapped back.",
        ),
        "Z3": Line(
            "Z3",
            "Two constraints per view on B = K^-T K^-1 (r1, r2 orthonormal)",
            r"\mathbf{h}_1^T B\,\mathbf{h}_2 = 0,\quad \mathbf{h}_1^T B\,\mathbf{h}_1 = "
            r"\mathbf{h}_2^T B\,\mathbf{h}_2\quad\Longleftrightarrow\quad "
            r"\begin{bmatrix}\mathbf{v}_{12}^T \\ (\mathbf{v}_{11} - \mathbf{v}_{22})^T"
            r"\end{bmatrix}\mathbf{b} = 0",
            "b = (B11, B12, B22, B13, B23, B33) and v_ij = (h_i1 h_j1, h_i1 h_j2 + h_i2 h_j1, "
            "h_i2 h_j2, h_i3 h_j1 + h_i1 h_j3, h_i3 h_j2 + h_i2 h_j3, h_i3 h_j3) (Zhang's eq. 7). "
            "H is first taken to pixels centred on the image and scaled by (w + h) / 2, so that "
            "the entries of b are of one size (K' = N K, still upper triangular).",
        ),
        "Z9": Line(
            "Z9",
            "The {rows} x 6 system V b = 0 and its singular values",
            r"V\,\mathbf{b} = 0,\quad \mathbf{b} = \text{the last right singular vector of } V,"
            r"\quad \operatorname{rank} V = 5 \text{ for a unique } \mathbf{b}",
            "b has 6 entries and is known up to scale: 5 unknowns. Each view adds 2 equations: "
            "1 view gives rank 2, 2 views rank 4 (one more equation, zero skew B12 = 0, makes "
            "5), 3 views in different orientations rank 5.",
        ),
        "K": Line(
            "",
            "K in closed form from b (Zhang's Appendix B)",
            r"v_0 = \frac{B_{12}B_{13} - B_{11}B_{23}}{B_{11}B_{22} - B_{12}^2},\ "
            r"\lambda = B_{33} - \frac{B_{13}^2 + v_0(B_{12}B_{13} - B_{11}B_{23})}{B_{11}},\ "
            r"\alpha = \sqrt{\lambda / B_{11}},\ "
            r"\beta = \sqrt{\frac{\lambda B_{11}}{B_{11}B_{22} - B_{12}^2}},\ "
            r"\gamma = -\frac{B_{12}\alpha^2\beta}{\lambda},\ "
            r"u_0 = \frac{\gamma v_0}{\beta} - \frac{B_{13}\alpha^2}{\lambda}",
            "K = [[alpha, gamma, u0], [0, beta, v0], [0, 0, 1]]: the linear (closed-form) K, "
            "before any refinement. gamma is the skew (the lecture's -alpha cot theta).",
        ),
        "Rt": Line(
            "",
            "Each view's R and t from K^-1 H, R made orthonormal",
            r"\mathbf{r}_1 = \lambda K^{-1}\mathbf{h}_1,\ \mathbf{r}_2 = \lambda K^{-1}"
            r"\mathbf{h}_2,\ \mathbf{r}_3 = \mathbf{r}_1 \times \mathbf{r}_2,\ \mathbf{t} = "
            r"\lambda K^{-1}\mathbf{h}_3,\ \lambda = 1 / |K^{-1}\mathbf{h}_1|,\ "
            r"R \leftarrow UV^T",
            "The sign of lambda puts the board in front of the camera (t_z > 0). With noise "
            "[r1 r2 r3] is not quite a rotation: the nearest one (Frobenius) is U V^T of its SVD. "
            "orthonormality_error is |R^T R - I| before that.",
        ),
        "model": Line(
            "",
            "The joint model: every view's pose, one K, OpenCV's distortion",
            r"\hat{\mathbf{p}}_{ij} = \mathbf{c} + K_2\,\mathbf{d}(\mathbf{n}_{ij}),\ "
            r"\mathbf{n}_{ij} = \pi(R_j \mathbf{X}_i + \mathbf{t}_j),\ "
            r"\mathbf{d}(\mathbf{n}) = \mathbf{n}(1 + k_1 r^2 + k_2 r^4 + k_3 r^6) + "
            r"\begin{bmatrix} 2p_1xy + p_2(r^2 + 2x^2) \\ p_1(r^2 + 2y^2) + 2p_2xy\end{bmatrix}",
            "The refine method's chain (rigid motion, pinhole, distortion, pixels) with one pose "
            "per view and OpenCV's distortion (k1, k2, p1, p2, k3, applied to the ideal point), "
            "so that the result compares with cv2.calibrateCamera. Zero skew unless freed, as "
            "OpenCV.",
        ),
        "lm": Line(
            "",
            "Nonlinear least squares over K, distortion and {n_views} poses ({n_free} parameters)",
            r"\min_{K, \mathbf{k}, \{R_j, \mathbf{t}_j\}}\ \tfrac12\sum_{j}\sum_i "
            r"|\mathbf{p}_{ij} - \hat{\mathbf{p}}_{ij}|^2",
            "scipy.optimize.least_squares, Levenberg-Marquardt, from the closed-form K, zero "
            "distortion and the poses above, with the analytic Jacobian (the chain rule through "
            "the model; the poses' columns are zero outside their own view's rows).",
        ),
        "covariance": Line(
            "",
            "The covariance from the Jacobian at the optimum",
            r"\Sigma = s^2 (J^TJ)^{-1},\quad s^2 = \frac{\sum |\mathbf{r}|^2}{2n - p}",
            "To first order, for independent Gaussian pixel noise of the estimated size s.",
        ),
        "sigma": Line(
            "",
            "One standard deviation per intrinsic and distortion parameter",
            r"\sigma_j = \sqrt{\Sigma_{jj}}",
            "The poses' sigmas are in the covariance too; "
            "listed here are K's and the distortion's.",
        ),
        "views": Line(
            "",
            "Residuals per view and the worst view",
            r"\mathrm{RMS}_j = \sqrt{\tfrac{1}{n_j}\sum_i |\mathbf{p}_{ij} - "
            r"\hat{\mathbf{p}}_{ij}|^2}",
            "A view far worse than the others is the first suspect: a blurred photograph, a "
            "board that was not flat, corners found in the wrong order. rms_without_worst_px is "
            "the RMS of all the other views' points under the same fit.",
        ),
        "rms": Line(
            "",
            "Reprojection with distortion and the RMS error",
            r"\mathrm{RMS} = \sqrt{\tfrac{1}{n}\sum |\mathbf{p} - \hat{\mathbf{p}}|^2}",
        ),
    }
)

ONE_VIEW = (
    "one view of a flat board cannot give K: its homography gives 2 equations on b (rank 2 of "
    "V, 6 unknowns up to scale: 5), and even with zero skew (B12 = 0) 3 of the 5; take at least 2 "
    "views (with zero skew assumed) or 3 in different orientations"
)
PARALLEL_VIEWS = (
    "the views do not fix K: V has rank {rank} < 5 (its smallest singular values "
    "{small}, relative to the largest): the boards are parallel to each other (or only "
    "translated, or turned about the optical axis); tilt the board differently in each view"
)
ZERO_SKEW_NOTE = (
    "2 views give 4 equations for 5 unknowns: zero skew (B12 = 0, gamma = 0) is assumed, the "
    "row (0, 1, 0, 0, 0, 0) added to V"
)
