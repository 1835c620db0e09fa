"""Colours and sizes of the recording, shared by what is logged and by the blueprint."""

ASPHALT_RGB = (112, 112, 108)
"""Background of the top view: the grey testbed."""
BLACK_TAPE_RGB = (20, 20, 20)
TEAL_TAPE_RGB = (0, 150, 150)
EDGE_RGBA = (255, 255, 255, 110)
"""The black/teal edge, drawn as a thin, faint line between the strips (a bright one makes the
tape look like a raised rim)."""

CAR_RGB = (
    (255, 140, 0),  # orange
    (255, 235, 59),  # yellow
    (236, 64, 122),  # pink
    (66, 133, 244),  # blue
    (124, 252, 0),  # lime
    (255, 255, 255),  # white
    (171, 71, 188),  # purple
    (255, 87, 34),  # red-orange
)
"""Car colours, in convoy order, repeating after eight cars; none close to grey, black or teal."""

UPPER_RGB = (0, 200, 200)
"""U, the sum that declares teal."""
LOWER_RGB = (190, 190, 190)
"""L, the sum that declares black (light grey: black would vanish on the dark plot)."""
RAW_ALPHA = 170
"""Raw samples are drawn as pale dots around the filtered line."""
RAW_MARKER_SIZE = 1.5

CAR_RADIUS_M = 0.022
CAMERA_RADIUS_M = 0.008
OBSTACLE_RADIUS_M = 0.045
"""A car left without its agent is drawn inside a ring this wide [m]."""
OBSTACLE_RGBA = (230, 230, 230, 120)
OBSTACLE_LABEL = "no agent"
HEADING_LENGTH_M = 0.07
HEADING_RADIUS_M = 0.004
TRAIL_RADIUS_M = 0.003
EDGE_RADIUS_M = 0.0008


def car_rgb(index: int) -> tuple[int, int, int]:
    """The colour of the car at `index` in the recorder's car order."""
    return CAR_RGB[index % len(CAR_RGB)]


def with_alpha(rgb: tuple[int, int, int], alpha: int) -> tuple[int, int, int, int]:
    return (*rgb, alpha)


def paler(rgb: tuple[int, int, int], towards_white: float = 0.5) -> tuple[int, int, int]:
    """The colour moved `towards_white` (0..1) of the way to white."""
    return tuple(round(c + towards_white * (255 - c)) for c in rgb)


ESTIMATE_RGBA = (255, 170, 30, 230)
"""The fleet's boundary estimate: orange, over the tape."""
ESTIMATE_RADIUS_M = 0.002
ESTIMATE_BAND_RGBA = (255, 170, 30, 110)
ESTIMATE_BAND_RADIUS_M = 0.001
