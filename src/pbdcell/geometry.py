"""Small rotation helpers in plain Python, for per-frame paths where scipy's overhead dominates."""
from __future__ import annotations

import math


def quat_xyzw_from_matrix(R) -> list[float]:
    """Unit quaternion [x, y, z, w] (w >= 0) of a rotation matrix (Shepperd's method, stable for any angle)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = ((float(v) for v in row) for row in R)
    trace = r00 + r11 + r22
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s]
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = [0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s]
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = [(r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = [(r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s]
    if q[3] < 0.0:
        q = [-v for v in q]
    norm = math.sqrt(sum(v * v for v in q))
    return [v / norm for v in q]
