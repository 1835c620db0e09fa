"""Closed boundary curves: dense counter-clockwise polylines built from simple shapes or a file.

Every constructor builds the shape in its own frame, orients it counter-clockwise (interior on
the left), resamples it so consecutive vertices are about `spacing_m` apart along the curve, then
rotates it by `rotation_rad` about the origin and translates it by `center_m` [m; world frame].
"""

import math
import os
from dataclasses import dataclass

import numpy as np

from scenario.closed_curve import ClosedCurve, signed_area_m2

_MIN_VERTICES = 8
"""Fewest vertices a resampled curve may have (else `spacing_m` is too coarse for the shape)."""
_CORNER_RAD = math.radians(10.0)
"""A polyline file's vertices turning more than this are kept as vertices when resampling."""
OPEN_ESTIMATE_MARK = "# tidemark boundary estimate: open"
"""First line of a boundary estimate that never closed (base_station.estimate_file)."""


def ellipse(
    a_m: float,
    b_m: float,
    center_m=(0.0, 0.0),
    rotation_rad: float = 0.0,
    spacing_m: float = 0.004,
) -> ClosedCurve:
    """Ellipse with semi-axes a_m along its x and b_m along its y [m], vertices on the ellipse."""
    _check_positive(a_m=a_m, b_m=b_m)
    _check_positive(spacing_m=spacing_m)
    # Arc length of x = a cos θ, y = b sin θ from a fine chord sum, inverted by interpolation.
    theta = np.linspace(0.0, 2.0 * np.pi, 65537)
    fine = np.stack([a_m * np.cos(theta), b_m * np.sin(theta)], axis=1)
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(fine, axis=0).T))))
    n = _vertex_count(arc[-1], spacing_m)
    t = np.interp(np.arange(n) * (arc[-1] / n), arc, theta)
    pts = np.stack([a_m * np.cos(t), b_m * np.sin(t)], axis=1)
    return ClosedCurve(_place(pts, center_m, rotation_rad))


def stadium(
    straight_m: float,
    radius_m: float,
    center_m=(0.0, 0.0),
    rotation_rad: float = 0.0,
    spacing_m: float = 0.004,
) -> ClosedCurve:
    """Two semicircles of radius_m joined by straights of straight_m along x [m]."""
    _check_positive(radius_m=radius_m)
    _check_positive(spacing_m=spacing_m)
    if not (math.isfinite(straight_m) and straight_m >= 0.0):
        raise ValueError(f"straight_m must be finite and >= 0, got {straight_m}")
    half, r = 0.5 * straight_m, radius_m
    pieces = [
        _Line((-half, -r), (half, -r)),
        _Arc((half, 0.0), r, -0.5 * np.pi, np.pi),
        _Line((half, r), (-half, r)),
        _Arc((-half, 0.0), r, 0.5 * np.pi, np.pi),
    ]
    return ClosedCurve(_place(_sample_pieces(pieces, spacing_m), center_m, rotation_rad))


def rounded_polygon(
    vertices_m,
    corner_radius_m: float,
    center_m=(0.0, 0.0),
    rotation_rad: float = 0.0,
    spacing_m: float = 0.004,
) -> ClosedCurve:
    """Simple polygon (convex or not) whose corners are circular arcs tangent to both edges.

    vertices_m (M, 2) [m] in either orientation; corner_radius_m [m] is the same at every corner
    (0 keeps sharp corners). Raises ValueError if there are fewer than 3 vertices, an edge has
    zero length, edges cross or fold back, or two corner arcs do not fit on an edge.
    """
    verts = _polygon_vertices(vertices_m, "vertices_m")
    if not (math.isfinite(corner_radius_m) and corner_radius_m >= 0.0):
        raise ValueError(f"corner_radius_m must be finite and >= 0, got {corner_radius_m}")
    _check_positive(spacing_m=spacing_m)
    m = len(verts)
    d_out = np.roll(verts, -1, axis=0) - verts  # edge i: vertex i -> vertex i + 1
    edge_len = np.hypot(d_out[:, 0], d_out[:, 1])
    u_out = d_out / edge_len[:, None]
    u_in = np.roll(u_out, 1, axis=0)
    turn = np.arctan2(
        u_in[:, 0] * u_out[:, 1] - u_in[:, 1] * u_out[:, 0],
        np.sum(u_in * u_out, axis=1),
    )
    if np.any(np.abs(turn) > np.pi - 1e-9):
        i = int(np.argmax(np.abs(turn)))
        raise ValueError(f"vertices_m: the edges at vertex {i} fold back onto each other")
    # Tangent points lie tan(|turn|/2)·r from the vertex along both edges.
    setback = corner_radius_m * np.tan(0.5 * np.abs(turn))
    needed = setback + np.roll(setback, -1)
    if np.any(needed > edge_len * (1.0 + 1e-12)):
        i = int(np.argmax(needed - edge_len))
        raise ValueError(
            f"corner_radius_m={corner_radius_m} does not fit: edge {i} (vertex {i} to "
            f"{(i + 1) % m}) is {edge_len[i]:.6g} m long but its two corner arcs need "
            f"{needed[i]:.6g} m"
        )
    pieces: list[_Line | _Arc] = []
    for i in range(m):
        t_in = verts[i] - setback[i] * u_in[i]
        t_out = verts[i] + setback[i] * u_out[i]
        if setback[i] > 0.0:
            left = np.array([-u_in[i, 1], u_in[i, 0]])
            centre = t_in + corner_radius_m * np.sign(turn[i]) * left
            start = math.atan2(t_in[1] - centre[1], t_in[0] - centre[0])
            pieces.append(_Arc(tuple(centre), corner_radius_m, start, float(turn[i])))
        nxt = verts[(i + 1) % m] - setback[(i + 1) % m] * u_out[i]
        pieces.append(_Line(tuple(t_out), tuple(nxt)))
    return ClosedCurve(_place(_sample_pieces(pieces, spacing_m), center_m, rotation_rad))


def polyline_file(
    path,
    center_m=(0.0, 0.0),
    rotation_rad: float = 0.0,
    spacing_m: float = 0.004,
) -> ClosedCurve:
    """Closed polyline read from a text file and resampled to about spacing_m by arc length.

    The file holds one vertex "x,y" [m] per line, or a CSV whose header line names columns
    x_m and y_m (as the fleet's `boundary_estimate.csv`, which is refused when its estimate
    is open); text after '#' and blank lines are ignored;
    the polygon closes implicitly (a last vertex equal to the first is dropped). Vertices where
    the outline turns by more than 10° are kept; between them the outline is resampled
    uniformly, which smooths (by under a spacing) any gentler bends. Coordinates are
    taken as given, then rotated and translated like every other shape. Raises ValueError naming
    the path (and line) on unreadable or degenerate content.
    """
    _check_positive(spacing_m=spacing_m)
    name = os.fspath(path)
    try:
        with open(name, encoding="utf-8") as f:
            lines = f.readlines()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{name}: cannot read polyline file: {e}") from e
    rows, line_numbers = [], []
    columns = None  # (x, y) column indices, after a header line naming x_m and y_m
    for number, raw in enumerate(lines, start=1):
        if raw.startswith(OPEN_ESTIMATE_MARK):
            raise ValueError(
                f"{name}, line {number}: an open boundary estimate (the fleet never came round "
                "it) is not a closed boundary"
            )
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        fields = [f.strip() for f in text.split(",")]
        if columns is None and not rows and "x_m" in fields and "y_m" in fields:
            columns = (fields.index("x_m"), fields.index("y_m"))
            continue
        try:
            if columns is None and len(fields) != 2:
                raise ValueError
            ix, iy = columns or (0, 1)
            xy = (float(fields[ix]), float(fields[iy]))
        except (ValueError, IndexError):
            expected = "'x,y' in metres" if columns is None else "a row of the header's columns"
            raise ValueError(
                f"{name}, line {number}: expected {expected}, got {raw.strip()!r}"
            ) from None
        if not all(math.isfinite(v) for v in xy):
            raise ValueError(f"{name}, line {number}: non-finite coordinate {raw.strip()!r}")
        rows.append(xy)
        line_numbers.append(number)
    if len(rows) >= 2 and rows[-1] == rows[0]:
        rows.pop()
        line_numbers.pop()
    pts = np.array(rows, dtype=np.float64).reshape(-1, 2)
    for i in range(len(pts) - 1):
        if np.array_equal(pts[i], pts[i + 1]):
            raise ValueError(
                f"{name}, line {line_numbers[i + 1]}: vertex repeats the previous one "
                f"(line {line_numbers[i]})"
            )
    try:
        verts = _polygon_vertices(pts, "polyline")
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None
    pts = _sample_pieces(_polyline_pieces(verts), spacing_m)
    return ClosedCurve(_place(pts, center_m, rotation_rad))


@dataclass(frozen=True)
class _Line:
    start_m: tuple[float, float]
    end_m: tuple[float, float]

    @property
    def length_m(self) -> float:
        return math.dist(self.start_m, self.end_m)

    def at(self, frac: np.ndarray) -> np.ndarray:
        p0, p1 = np.asarray(self.start_m), np.asarray(self.end_m)
        return p0 + frac[:, None] * (p1 - p0)


@dataclass(frozen=True)
class _Arc:
    centre_m: tuple[float, float]
    radius_m: float
    start_rad: float
    sweep_rad: float
    """Signed: positive counter-clockwise."""

    @property
    def length_m(self) -> float:
        return self.radius_m * abs(self.sweep_rad)

    def at(self, frac: np.ndarray) -> np.ndarray:
        angle = self.start_rad + frac * self.sweep_rad
        return np.asarray(self.centre_m) + self.radius_m * np.stack(
            [np.cos(angle), np.sin(angle)], axis=1
        )


@dataclass(frozen=True, eq=False)
class _Polyline:
    vertices_m: np.ndarray
    """(k + 1, 2) open chain."""

    @property
    def length_m(self) -> float:
        return float(np.sum(np.hypot(*np.diff(self.vertices_m, axis=0).T)))

    def at(self, frac: np.ndarray) -> np.ndarray:
        cum = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(self.vertices_m, axis=0).T))))
        s = frac * cum[-1]
        return np.stack([np.interp(s, cum, self.vertices_m[:, k]) for k in (0, 1)], axis=1)


def _sample_pieces(pieces, spacing_m: float) -> np.ndarray:
    """Vertices along a closed chain of pieces, each piece split into equal arc lengths of about
    spacing_m (so the joints between pieces are vertices)."""
    chunks = []
    for piece in pieces:
        length = piece.length_m
        if length > 1e-3 * spacing_m:
            n = max(1, round(length / spacing_m))
            chunks.append(piece.at(np.arange(n) / n))
    pts = np.concatenate(chunks)
    if len(pts) < _MIN_VERTICES:
        raise ValueError(
            f"spacing_m={spacing_m} is too coarse for this shape "
            f"(gives {len(pts)} vertices, need at least {_MIN_VERTICES})"
        )
    return pts


def _polyline_pieces(verts: np.ndarray) -> list[_Polyline]:
    """Closed polygon split at its corners (turns over _CORNER_RAD) into open chains."""
    m = len(verts)
    u_out = np.roll(verts, -1, axis=0) - verts
    u_in = np.roll(u_out, 1, axis=0)
    turn = np.arctan2(
        u_in[:, 0] * u_out[:, 1] - u_in[:, 1] * u_out[:, 0], np.sum(u_in * u_out, axis=1)
    )
    corners = np.flatnonzero(np.abs(turn) > _CORNER_RAD)
    if len(corners) == 0:
        corners = np.array([0])
    ends = np.append(corners[1:], corners[0] + m)
    return [_Polyline(verts[np.arange(a, b + 1) % m]) for a, b in zip(corners, ends, strict=True)]


def _polygon_vertices(vertices_m, what: str) -> np.ndarray:
    """Validated polygon vertices (M, 2), counter-clockwise, closing vertex dropped."""
    verts = np.array(vertices_m, dtype=np.float64)
    if verts.ndim != 2 or verts.shape[1] != 2:
        raise ValueError(f"{what} must have shape (M, 2), got {verts.shape}")
    if len(verts) >= 2 and np.array_equal(verts[0], verts[-1]):
        verts = verts[:-1]
    if len(verts) < 3:
        raise ValueError(f"{what} needs at least 3 vertices, got {len(verts)}")
    if not np.all(np.isfinite(verts)):
        raise ValueError(f"{what} contains non-finite values")
    edge = np.roll(verts, -1, axis=0) - verts
    edge_len = np.hypot(edge[:, 0], edge[:, 1])
    if np.any(edge_len <= 0.0):
        i = int(np.argmin(edge_len))
        raise ValueError(
            f"{what}: degenerate edge {i} (vertex {i} equals vertex {(i + 1) % len(verts)})"
        )
    _check_edges_do_not_cross(verts, what)
    area = signed_area_m2(verts)
    scale = float(np.max(edge_len))
    if abs(area) <= 1e-12 * scale * scale:
        raise ValueError(f"{what}: the polygon encloses no area (collinear vertices)")
    return verts if area > 0.0 else verts[::-1].copy()


def _check_edges_do_not_cross(verts: np.ndarray, what: str) -> None:
    """Raise if two non-adjacent edges of the closed polygon cross properly."""
    m = len(verts)
    a, b = verts, np.roll(verts, -1, axis=0)

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    for lo in range(0, m, 256):
        i = np.arange(lo, min(lo + 256, m))[:, None]
        j = np.arange(m)[None, :]
        ai, bi, aj, bj = a[i], b[i], a[j], b[j]
        crosses = (orient(ai, bi, aj) * orient(ai, bi, bj) < 0.0) & (
            orient(aj, bj, ai) * orient(aj, bj, bi) < 0.0
        )
        adjacent = (np.abs(i - j) <= 1) | (np.abs(i - j) == m - 1)
        hit = np.argwhere(crosses & ~adjacent)
        if len(hit):
            e1, e2 = int(hit[0, 0] + lo), int(hit[0, 1])
            raise ValueError(f"{what}: edges {e1} and {e2} cross (the polygon is not simple)")


def _vertex_count(length_m: float, spacing_m: float) -> int:
    n = round(length_m / spacing_m)
    if n < _MIN_VERTICES:
        raise ValueError(
            f"spacing_m={spacing_m} is too coarse for a curve {length_m:.6g} m long "
            f"(gives {n} vertices, need at least {_MIN_VERTICES})"
        )
    return n


def _place(pts: np.ndarray, center_m, rotation_rad: float) -> np.ndarray:
    """Rotate by rotation_rad about the origin, then translate by center_m."""
    centre = np.asarray(center_m, dtype=np.float64)
    if centre.shape != (2,) or not np.all(np.isfinite(centre)):
        raise ValueError(f"center_m must be two finite numbers, got {center_m!r}")
    if not math.isfinite(rotation_rad):
        raise ValueError(f"rotation_rad must be finite, got {rotation_rad}")
    c, s = math.cos(rotation_rad), math.sin(rotation_rad)
    rot = np.array([[c, -s], [s, c]])
    return pts @ rot.T + centre


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
