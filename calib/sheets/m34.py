r"""The words of the m34 method's derivation (eqs. 10-16), by step.

Keys: ``"10"``, ``"11"`` (build K, U), ``"12"``, ``"13"`` - ``"16"``,
``"checks"`` and ``"rms"`` (the homogeneous method's, :mod:`calib.sheets.homogeneous`).
"""

from __future__ import annotations

from ..derivation import Line, Sheet
from .homogeneous import CHECKS, RMS

__all__ = ["SHEET", "NORMALIZATION_NOTE"]

# Added to the Hartley normalization step (calib.normalization.normalization_step) of this method.
NORMALIZATION_NOTE = (
    "m34' = 1 in the normalized frame fixes the depth of the rig's centroid, which is in front of "
    "the camera, instead of the world origin's; M is divided by its m34 afterwards."
)

SHEET = Sheet(
    {
        "10": Line(
            "10",
            "Projection with the depth z",
            r"z\begin{bmatrix}u_i\\ v_i\\ 1\end{bmatrix} = "
            r"\mathcal{M}\begin{bmatrix}P_{ix}\\ P_{iy}\\ P_{iz}\\ 1\end{bmatrix}",
        ),
        "11": Line(
            "11",
            "Divide out z and set m34 = 1: the {rows} x 11 system K m = U",
            r"P_{ix}m_{11} + P_{iy}m_{12} + P_{iz}m_{13} + m_{14} - u_iP_{ix}m_{31} - "
            r"u_iP_{iy}m_{32} - u_iP_{iz}m_{33} = u_i m_{34}",
        ),
        "12": Line(
            "12",
            "Least squares (solved by QR/SVD, not by forming K^T K)",
            r"\mathbf{m} = (\mathcal{K}^T\mathcal{K})^{-1}\mathcal{K}^T\mathcal{U}",
            "The normal equations would square the condition number shown here. Scaling each "
            "column of K to unit length changes no solution and brings it down to "
            "condition_columns_scaled; m is solved that way.",
        ),
        "13": Line(
            "13",
            "M with m34 = 1 is K [R | t] divided by m34 (no skew)",
            r"m_{34}\begin{bmatrix}\mathbf{m}_1^T & m_{14}\\ \mathbf{m}_2^T & m_{24}\\ "
            r"\mathbf{m}_3^T & 1\end{bmatrix} = \begin{bmatrix}\alpha & 0 & u_0 & 0\\ "
            r"0 & \beta & v_0 & 0\\ 0 & 0 & 1 & 0\end{bmatrix}\begin{bmatrix}\mathbf{r}_1^T & "
            r"t_x\\ \mathbf{r}_2^T & t_y\\ \mathbf{r}_3^T & t_z\\ \mathbf{0}^T & 1\end{bmatrix}",
        ),
        "14": Line(
            "14",
            "m34 from |r3| = 1",
            r"m_{34}\mathbf{m}_3 = \mathbf{r}_3,\ |\mathbf{r}_3| = 1\ \Rightarrow\ "
            r"m_{34} = \frac{1}{|\mathbf{m}_3|}",
        ),
        "15": Line(
            "15",
            "r3, focal lengths and principal point",
            r"\mathbf{r}_3 = m_{34}\mathbf{m}_3,\ "
            r"\alpha = m_{34}^2|\mathbf{m}_1\times\mathbf{m}_3|,\ "
            r"\beta = m_{34}^2|\mathbf{m}_2\times\mathbf{m}_3|,\ "
            r"u_0 = m_{34}^2\,\mathbf{m}_1^T\mathbf{m}_3,\ "
            r"v_0 = m_{34}^2\,\mathbf{m}_2^T\mathbf{m}_3",
        ),
        "16": Line(
            "16",
            "r1, r2 and the translation",
            r"\mathbf{r}_1 = \frac{m_{34}}{\alpha}(\mathbf{m}_1 - u_0\mathbf{m}_3),\ "
            r"\mathbf{r}_2 = \frac{m_{34}}{\beta}(\mathbf{m}_2 - v_0\mathbf{m}_3),\ t_z = m_{34},\ "
            r"t_x = \frac{m_{34}}{\alpha}(m_{14} - u_0),\ t_y = \frac{m_{34}}{\beta}(m_{24} - v_0)",
        ),
        "checks": CHECKS,
        "rms": RMS,
    }
)
