"""Photo-like test images of a cable on a table, generated: a light wood-grained table
under a lighting gradient, a dark (not black) cable with a highlight along it, and on
request a dark table edge or a red cable crossing it. The offline, licence-clean
stand-in for real photographs in the tests and the real-images notebook."""

import cv2
import numpy as np

PATH = np.array([[120, 300], [200, 220], [300, 200], [400, 230], [500, 320]])


def cable_points(path=PATH, samples=400) -> np.ndarray:
    t = np.linspace(0, 1, samples)
    s = np.linspace(0, 1, len(path))
    return np.column_stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])])


def photo(dark_edge=False, crossing=False, seed=0, cable=(62, 62, 68)) -> np.ndarray:
    """A light, wood-textured table under a lighting gradient with a highlight, a dark
    (not black) cable (``cable``: its RGB), and optionally a dark table edge or a red
    cable crossing it."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:480, 0:640]
    grain = 12 * np.sin(u / 9.0 + 3 * np.sin(v / 40.0)) + rng.normal(0, 4, (480, 640))
    image = np.stack([205 + grain, 180 + grain, 140 + grain], axis=-1)
    if dark_edge:
        image[:, :40] = (30, 25, 20)  # the table's dark edge, larger than the cable
    image = np.ascontiguousarray(np.clip(image, 0, 255).astype(np.uint8))
    cv2.polylines(image, [np.round(cable_points()).astype(np.int32)], False, cable, 9)
    cv2.polylines(image, [np.round(cable_points()[150:190]).astype(np.int32) + [0, -2]],
                  False, (140, 140, 145), 2)  # a highlight along the insulation
    if crossing:
        cv2.line(image, (300, 80), (310, 330), (200, 30, 30), 10)
    light = 0.75 + 0.4 * u / 640  # a lighting gradient over everything: brighter right
    return np.clip(image * light[..., None], 0, 255).astype(np.uint8)
