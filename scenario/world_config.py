"""A scenario's `[world]`: the boundary (its kind and placement), the tape pair, the
boundary's motion."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    Discriminator,
    Field,
    Tag,
    ValidationInfo,
    field_validator,
    model_validator,
)

from scenario.section import SECTION, XY
from tidemark.scenario_error import KeyedValueError


class _BoundaryPlacement(BaseModel):
    model_config = SECTION

    kind: str  # each shape narrows it to its Literal; declared here so dumps list it first
    center_m: XY = Field((0.0, 0.0), description="Shape's centre [m; world frame].")
    rotation_deg: float = Field(0.0, description="Rotation about the centre [deg; CCW from +x].")


class EllipseBoundary(_BoundaryPlacement):
    """An ellipse with semi-axes ``a_m`` along x and ``b_m`` along y (before rotation)."""

    kind: Literal["ellipse"] = "ellipse"
    a_m: float = Field(0.80, gt=0, description="Semi-axis along x [m].")
    b_m: float = Field(0.55, gt=0, description="Semi-axis along y [m].")


class StadiumBoundary(_BoundaryPlacement):
    """Two straights of ``straight_m`` joined by half circles of ``radius_m``."""

    kind: Literal["stadium"] = "stadium"
    straight_m: float = Field(0.6, ge=0, description="Length of each straight [m].")
    radius_m: float = Field(0.4, gt=0, description="Radius of the end half circles [m].")


class PolygonBoundary(_BoundaryPlacement):
    """A closed polygon (vertices in order, not repeated) with rounded corners."""

    kind: Literal["polygon"] = "polygon"
    vertices_m: list[XY] = Field(
        min_length=3, description="Vertices [m; shape frame], at least 3, not all collinear."
    )
    corner_radius_m: float = Field(0.1, ge=0, description="Radius of the rounded corners [m].")

    @field_validator("vertices_m")
    @classmethod
    def _has_area(cls, vertices: list[tuple[float, float]]) -> list[tuple[float, float]]:
        # A = ½ |Σ (x_i·y_{i+1} − x_{i+1}·y_i)|  (shoelace)
        twice_area = sum(
            x0 * y1 - x1 * y0
            for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1], strict=True)
        )
        if abs(twice_area) < 1e-12:
            raise ValueError("expected vertices enclosing an area, got collinear points")
        return vertices


class PolylineBoundary(_BoundaryPlacement):
    """A closed curve read from a file; ``path`` is stored resolved (absolute)."""

    kind: Literal["polyline"] = "polyline"
    path: str = Field(
        min_length=1,
        description="Polyline file; relative paths resolve against the scenario file's folder.",
    )

    @field_validator("path")
    @classmethod
    def _resolve(cls, path: str, info: ValidationInfo) -> str:
        return resolved_file(path, info)


def resolved_file(path: str, info: ValidationInfo) -> str:
    """A file named in a scenario, resolved against the scenario file's folder (absolute);
    as given when the scenario was not loaded from a file."""
    base_dir = (info.context or {}).get("base_dir")
    if base_dir is None:  # not loaded from a file: keep as given
        return path
    resolved = (Path(base_dir) / Path(path).expanduser()).resolve()
    if not resolved.is_file():
        raise ValueError(f"expected an existing file, got {path!r} (looked at {resolved})")
    return str(resolved)


class StraightBoundary(_BoundaryPlacement):
    """A straight edge of ``length_m`` along x (the caller closes it as a long thin shape)."""

    kind: Literal["straight"] = "straight"
    length_m: float = Field(20.0, gt=0, description="Length of the straight edge [m].")


GENERATED_FAMILY_KEYS: dict[str, str] = {
    "smooth": "radius_m",
    "polygon": "radius_m",
    "polygon-concave": "radius_m",
    "stadium": "radius_m",
    "ellipse": "eccentricity",
    "straight": "length_m",
}
"""The key of each family of `scenario.boundary_families` that carries its parameter."""


class GeneratedBoundary(_BoundaryPlacement):
    """A boundary of a family of `scenario.boundary_families`, drawn from its own seed; the
    family's parameter under its own key, the family's default when left out."""

    kind: Literal["generated"] = "generated"
    family: Literal["smooth", "polygon", "polygon-concave", "stadium", "ellipse", "straight"] = (
        Field("smooth", description="The family of shapes.")
    )
    shape_seed: int = Field(0, ge=0, description="Seed of the shape (not of the noise).")
    radius_m: float | None = Field(
        None,
        gt=0,
        description="smooth: tightest radius of curvature; polygon, polygon-concave: corner "
        "radius; stadium: half circles' radius [m].",
    )
    eccentricity: float | None = Field(None, ge=0, le=0.95, description="ellipse [ratio].")
    length_m: float | None = Field(None, gt=0, description="straight: its length [m].")

    @model_validator(mode="after")
    def _keys_of_the_family(self) -> GeneratedBoundary:
        own = GENERATED_FAMILY_KEYS[self.family]
        for key in sorted(set(GENERATED_FAMILY_KEYS.values()) - {own}):
            if getattr(self, key) is not None:
                raise KeyedValueError(
                    (key,), f"expected no {key} for family {self.family!r} (its key is {own})"
                )
        return self

    @property
    def parameter(self) -> float | None:
        """The family's parameter (None: the family's default)."""
        return getattr(self, GENERATED_FAMILY_KEYS[self.family])


_BOUNDARY_KINDS: dict[str, type[_BoundaryPlacement]] = {
    "ellipse": EllipseBoundary,
    "stadium": StadiumBoundary,
    "polygon": PolygonBoundary,
    "polyline": PolylineBoundary,
    "straight": StraightBoundary,
    "generated": GeneratedBoundary,
}


def _boundary_kind(value: Any) -> Any:
    """Discriminator: a table without ``kind`` is an ellipse (the default boundary)."""
    if isinstance(value, dict):
        return value.get("kind", "ellipse")
    return getattr(value, "kind", None)


Boundary = Annotated[
    Annotated[EllipseBoundary, Tag("ellipse")]
    | Annotated[StadiumBoundary, Tag("stadium")]
    | Annotated[PolygonBoundary, Tag("polygon")]
    | Annotated[PolylineBoundary, Tag("polyline")]
    | Annotated[StraightBoundary, Tag("straight")]
    | Annotated[GeneratedBoundary, Tag("generated")],
    Discriminator(_boundary_kind),
]


class TapeConfig(BaseModel):
    """The tape pair: black outside, teal inside; the boundary is the black/teal edge."""

    model_config = SECTION

    black_width_m: float = Field(0.05, gt=0, description="Black strip width, outside [m].")
    teal_width_m: float = Field(0.05, gt=0, description="Teal strip width, inside [m].")


class BoundaryMotionConfig(BaseModel):
    """The tape's drift over the run: carried at ``velocity_mps`` and turned at
    ``angular_rate_deg_s`` about ``pivot_m`` (`sim_world.boundary_motion`); still by default."""

    model_config = SECTION

    velocity_mps: XY = Field((0.0, 0.0), description="Drift velocity (x, y) [m/s; world frame].")
    angular_rate_deg_s: float = Field(0.0, description="Turn rate [deg/s; CCW].")
    pivot_m: XY | None = Field(
        None, description="Point it turns about [m; world frame]; default the edge's centroid."
    )


class WorldConfig(BaseModel):
    model_config = SECTION

    boundary: Boundary = Field(default_factory=EllipseBoundary)
    tape: TapeConfig = Field(default_factory=TapeConfig)
    boundary_motion: BoundaryMotionConfig = Field(default_factory=BoundaryMotionConfig)
