"""Small rotation helpers in plain Python, for per-frame paths where scipy's overhead dominates."""
from __future__ import annotations

import math


def quat_xyzw_from_matrix(R) -> list[float]:
    """Unit quaternion [x, y, z, w] (w >= 0) of a rotation matrix (Shepperd's method, stable for any angle)."""
    if hasattr(R, "tolist"):  # a numpy array: one conversion instead of nine numpy scalars
        R = R.tolist()
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    r00, r11, r22 = float(r00), float(r11), float(r22)
    r01, r02, r10, r12, r20, r21 = float(r01), float(r02), float(r10), float(r12), float(r20), float(r21)
    trace = r00 + r11 + r22
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        x, y, z, w = (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        x, y, z, w = 0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        x, y, z, w = (r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        x, y, z, w = (r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0.0:
        norm = -norm
    return [x / norm, y / norm, z / norm, w / norm]
