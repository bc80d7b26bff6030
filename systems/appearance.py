"""Colours and marker geometry, in one place: what the scene renders and what the
vision stages look for must agree.

RGBA values are for Drake's renderer (0..1); HSV ranges for OpenCV (H in [0, 180),
S and V in [0, 256)).
"""

import numpy as np

TABLE_RGBA = np.array([0.85, 0.85, 0.8, 1.0])
#: Rigid plates are uniformly coloured (blue), as in the paper.
OBJECT_RGBA = np.array([0.1, 0.3, 0.9, 1.0])
#: Handles and tools: saturated, so that their shaded sides are not taken for the dark
#: cable nor for the blue plate.
TOOL_RGBA = np.array([0.95, 0.75, 0.1, 1.0])
#: Cables are dark: they contrast with the light table.
CABLE_RGBA = np.array([0.12, 0.12, 0.12, 1.0])
#: The end-effector marker: a flat green disc over the grasp point.
MARKER_RGBA = np.array([0.1, 0.8, 0.1, 1.0])
MARKER_RADIUS = 0.012  # m

#: HSV ranges that find the blue plates and the green marker.
BLUE_HSV = ((100, 120, 60), (130, 255, 255))
GREEN_HSV = ((45, 120, 60), (75, 255, 255))
#: Cable pixels: value (brightness) at most this.
DARK_MAX_VALUE = 60
