"""The look shared by every figure, and saving one as PNG with the Agg canvas (no display)."""

from __future__ import annotations

import io
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch
from matplotlib.path import Path as MplPath
from PIL import Image

from deploy.figures.views import TapeRings

DPI = 100
PNG_COLORS = 128
"""Colours of the saved PNG's palette: the figures use a few flat colours and their
anti-aliased blends, and a palette keeps each file about a third of its full-colour size."""
TEAL = "#1a9e96"
BLACK_TAPE = "#202020"
ASPHALT = "#e6e6e6"
TAPE_ALPHA = 0.45
"""The strips are drawn light, so a path over them stays visible."""
TRUTH_SHADE = "#1a9e96"
FALSE_MARK = "#e6550d"
CAR_COLORS = ("#d62728", "#1f3fb4", "#8c2d9e", "#2c7d1a", "#b8860b")


def new_figure(width_in: float, height_in: float) -> Figure:
    """A figure on its own Agg canvas: no pyplot, no global state."""
    figure = Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def save_png(figure: Figure, path: Path) -> Path:
    """Render on the Agg canvas and write a palette PNG of `PNG_COLORS` colours."""
    path = Path(path)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    buffer.seek(0)
    with Image.open(buffer) as image:
        palette = image.convert("RGB").quantize(PNG_COLORS, method=Image.Quantize.MEDIANCUT)
        palette.save(path, format="PNG", optimize=True)
    return path


def car_color(position: int) -> str:
    return CAR_COLORS[position % len(CAR_COLORS)]


def draw_tape(ax, rings: TapeRings) -> None:
    """The two strips as filled rings on asphalt-grey, the edge as a thin line."""
    ax.set_facecolor(ASPHALT)
    for outer, inner, color, label in (
        (rings.black_outer_m, rings.edge_m, BLACK_TAPE, "black tape"),
        (rings.edge_m, rings.teal_inner_m, TEAL, "teal tape"),
    ):
        # The outer ring counter-clockwise, the inner one reversed: a ring with a hole.
        vertices = [*outer, *inner[::-1]]
        codes = [MplPath.MOVETO, *[MplPath.LINETO] * (len(outer) - 2), MplPath.CLOSEPOLY]
        codes += [MplPath.MOVETO, *[MplPath.LINETO] * (len(inner) - 2), MplPath.CLOSEPOLY]
        ax.add_patch(
            PathPatch(
                MplPath(vertices, codes),
                facecolor=color,
                alpha=TAPE_ALPHA,
                edgecolor="none",
                label=label,
            )
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
