"""Top-view outlines of the larynx for drawing the paper's Fig. 4 (pure geometry, no plotting).

Coordinates in metres in the thyroid frame of TH2007 eqs. 14-16: x medio-lateral (positive to
the subject's right), y antero-posterior (positive anterior), origin on the midline at the
cadaveric vocal-process tip; the anterior commissure is at (0, L0).

The outlines are schematic (the paper's figure is a sketch too): an arytenoid is a polygon drawn
around its vocal process, its CAJ centre and its muscular process, moved rigidly with the
arytenoid's effective rotation and translation; the glottis is the triangle between the
anterior commissure and the two vocal-process tips plus the posterior (cartilaginous) trapezoid
of :func:`posture.kernels.derive`.
"""

from __future__ import annotations

import numpy as np

from .params import PostureParams

# right arytenoid in its cadaveric position, relative to the vocal-process tip (mm); the CAJ
# centre (TBCM: 10.1, -10.1 mm) lies inside the base.
_ARYTENOID_MM = np.array(
    [[0.0, 0.0], [0.3, -2.0], [1.2, -7.0], [3.5, -11.5], [8.0, -13.5], [11.5, -11.0], [9.0, -5.5], [3.5, -1.6]]
)
#: points (mm, relative to the cadaveric tip) where the arrows of each muscle start
ATTACHMENTS_MM = {
    "LCA": (11.0, -10.5),
    "PCA": (9.5, -13.5),
    "IA": (1.2, -7.0),
    "TA": (0.0, 0.0),
    "CT": (5.0, -12.0),
}


def _rigid(points_m: np.ndarray, p: PostureParams, state: np.ndarray) -> np.ndarray:
    """Move cadaveric points (right side) with the arytenoid (eqs. 14-15 applied to any point)."""
    th, xa, ya = state[20], state[16], state[18]
    er, et = state[12], state[14]
    c, s = np.cos(th), np.sin(th)
    dx = points_m[:, 0] - p.x_caj_m
    dy = points_m[:, 1] - p.y_caj_m
    x = p.x_caj_m + c * dx - s * dy + xa
    y = p.y_caj_m + s * dx + c * dy + ya - p.fold_length_m * (er + et)
    return np.stack([x, y], axis=1)


def arytenoid_outline(p: PostureParams, state: np.ndarray, side: int = +1) -> np.ndarray:
    """Polygon (n, 2) of the right (side=+1) or left (side=-1) arytenoid."""
    pts = _ARYTENOID_MM * 1e-3 + np.array([p.x02_rest_m, 0.0])
    out = _rigid(pts, p, state)
    out[:, 0] *= side
    return out


def attachment(p: PostureParams, state: np.ndarray, muscle: str, side: int = +1) -> np.ndarray:
    """Where a muscle's arrow starts, moved with the arytenoid."""
    pt = np.array([ATTACHMENTS_MM[muscle]]) * 1e-3 + np.array([p.x02_rest_m, 0.0])
    out = _rigid(pt, p, state)[0]
    out[0] *= side
    return out


def glottis_outline(p: PostureParams, state: np.ndarray, derived: np.ndarray) -> np.ndarray:
    """Polygon of the open glottis: membranous triangle plus posterior trapezoid."""
    from .kernels import D_POST_GAP, D_PSI02, D_XI02

    xi = max(derived[D_XI02], 0.0)
    psi = derived[D_PSI02]
    post = 0.5 * derived[D_POST_GAP]
    y_post = psi - p.posterior_length_m
    return np.array(
        [[0.0, p.fold_length_m], [xi, psi], [post, y_post], [-post, y_post], [-xi, psi]]
    )


def thyroid_outline(p: PostureParams, n: int = 60) -> np.ndarray:
    """A schematic thyroid: a U open posteriorly, around the anterior commissure."""
    L0 = p.fold_length_m
    r = 0.55 * (L0 + 0.016)
    cy = L0 - r + 0.003
    a = np.linspace(np.radians(-25), np.radians(205), n)
    return np.stack([r * np.cos(a), cy + r * np.sin(a)], axis=1)
