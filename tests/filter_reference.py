"""The paper's filters written out once more, in plain Python, for tests to check the agent's
logged values against: no numpy, no numba, nothing shared with vehicle_agent.

prefilter: Inn = z(k) − ẑ(k), ẑ(k+1) = ẑ(k) + Gain·Inn (eqs. 5–6), ẑ starting at the first sample.
cusum: U(k) = max(0, z − B − c_u + U(k−1)), L(k) = min(0, z − B + c_l + L(k−1)) (eqs. 3–4);
the side turns teal (+1) when U > h, black (−1) when L < −h (the larger wins if both), and both
sums restart from 0 when it turns (docs/algorithm.md).
"""

from __future__ import annotations


def prefilter(samples, gain: float) -> list[float]:
    out, z_hat = [], None
    for z in samples:
        z_hat = float(z) if z_hat is None else z_hat + gain * (float(z) - z_hat)
        out.append(z_hat)
    return out


def cusum(samples, b: float, c_u: float, c_l: float, h: float):
    """Lists U, L and the declared side (+1 teal, −1 black, 0 not yet known) after each sample."""
    upper, lower, side, u, lo, s = [], [], [], 0.0, 0.0, 0
    for z in samples:
        u = max(0.0, float(z) - b - c_u + u)
        lo = min(0.0, float(z) - b + c_l + lo)
        new = s
        if u > h and s != 1 and (not (lo < -h and s != -1) or u >= -lo):
            new = 1
        elif lo < -h and s != -1:
            new = -1
        if new != s:
            u, lo, s = 0.0, 0.0, new
        upper.append(u)
        lower.append(lo)
        side.append(s)
    return upper, lower, side
