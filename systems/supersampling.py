"""A camera's pixels as a real sensor integrates them: a render at s times the resolution,
averaged over each s x s block (issue 27).

A renderer samples each pixel at its centre: an edge is a staircase of whole pixels
(with a post-process blur at the steps), and where it lies within a pixel is lost. A real
camera's pixel integrates the light over its area (and its optics blur a little more): a
pixel the edge crosses is the blend of object and background in proportion to their
shares, which is what lets the extraction place the edge to a fraction of a pixel
(``systems.subpixel``). Averaging a render of s x s samples per pixel gives that blend to
1 / s^2. The depth image is averaged over a block's valid depths (a real depth camera
mixes them at an edge too; a block without any is invalid as Drake marks it: infinite
when any of its samples was too far, else 0, too close), so both images stay aligned
pixel for pixel.

.. pydrake_system::

    name: AreaDownsampler
    input_ports:
    - color_image
    - depth_image (with depth)
    output_ports:
    - color_image
    - depth_image (with depth)
"""

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

#: The supersampling factors a camera may have: 1 (none) to 4 (16 samples a pixel).
SUPERSAMPLING = range(1, 5)


def _checked(shape: tuple, factor: int) -> tuple[int, int]:
    if factor not in SUPERSAMPLING:
        raise ValueError(f"the supersampling factor must be one of {list(SUPERSAMPLING)}, "
                         f"got {factor}")
    height, width = shape[:2]
    if height % factor or width % factor:
        raise ValueError(f"an image of {width} x {height} px is not a whole number of "
                         f"{factor} x {factor} blocks")
    return height // factor, width // factor


def area_downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """An (H, W, C) uint8 image averaged over ``factor`` x ``factor`` blocks (rounded)."""
    height, width = _checked(image.shape, factor)
    if factor == 1:
        return image.copy()
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)


def depth_downsample(depth: np.ndarray, factor: int, near: float, far: float) -> np.ndarray:
    """An (H, W) depth image (m) averaged over each block's depths within [near, far];
    where a block has none, inf if one of its samples was beyond ``far``, else 0."""
    height, width = _checked(depth.shape, factor)
    depth = np.asarray(depth, dtype=np.float32)
    valid = (np.isfinite(depth) & (depth >= near) & (depth <= far)).astype(np.float32)
    size = (width, height)
    # Block means by OpenCV's area resampling (exact for a whole factor): the valid depths'
    # sum and count per block, as means, so their ratio is the valid depths' mean.
    total = cv2.resize(np.where(valid > 0, depth, 0.0).astype(np.float32), size,
                       interpolation=cv2.INTER_AREA)
    count = cv2.resize(valid, size, interpolation=cv2.INTER_AREA)
    too_far = cv2.resize((depth > far).astype(np.float32), size,
                         interpolation=cv2.INTER_AREA) > 0
    empty = np.where(too_far, np.inf, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, empty).astype(np.float32)


class AreaDownsampler(LeafSystem):
    """A supersampled camera's images at its nominal resolution (``area_downsample``,
    ``depth_downsample``); the depth ports only when ``depth_range`` = (near, far) m."""

    def __init__(self, factor: int, depth_range: tuple[float, float] | None = None):
        super().__init__()
        if factor not in SUPERSAMPLING:
            raise ValueError(f"the supersampling factor must be one of "
                             f"{list(SUPERSAMPLING)}, got {factor}")
        self._factor, self._depth_range = int(factor), depth_range
        self._color_in = self.DeclareAbstractInputPort(
            "color_image", AbstractValue.Make(ImageRgba8U()))
        self._color_out = self.DeclareAbstractOutputPort(
            "color_image", lambda: AbstractValue.Make(ImageRgba8U()), self._calc_color,
            {self._color_in.ticket()})
        self._depth_in = self._depth_out = None
        if depth_range is not None:
            self._depth_in = self.DeclareAbstractInputPort(
                "depth_image", AbstractValue.Make(ImageDepth32F()))
            self._depth_out = self.DeclareAbstractOutputPort(
                "depth_image", lambda: AbstractValue.Make(ImageDepth32F()), self._calc_depth,
                {self._depth_in.ticket()})

    def get_color_image_input_port(self):
        return self._color_in

    def get_color_image_output_port(self):
        return self._color_out

    def get_depth_image_input_port(self):
        return self._depth_in

    def get_depth_image_output_port(self):
        return self._depth_out

    def _calc_color(self, context, value):
        small = area_downsample(self._color_in.Eval(context).data, self._factor)
        image = ImageRgba8U(small.shape[1], small.shape[0])
        image.mutable_data[:] = small
        value.set_value(image)

    def _calc_depth(self, context, value):
        data = self._depth_in.Eval(context).data[..., 0]
        small = depth_downsample(data, self._factor, *self._depth_range)
        image = ImageDepth32F(small.shape[1], small.shape[0])
        image.mutable_data[:] = small[..., None]
        value.set_value(image)
