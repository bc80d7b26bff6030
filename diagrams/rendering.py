"""The eye-to-hand camera: the scenario's ``camera:`` section, and the rendered camera
built from it through Drake's ``CameraConfig`` and ``ApplyCameraConfig``.

One section gives both sensors their camera: ``make_camera()`` is our pinhole model
(the projected sensor's exact projection, and the known pixels the vision needs), and
``drake_config()`` the same numbers (focal lengths, principal point, pose) as Drake's
``CameraConfig``, whose ``renderer_class`` picks the renderer:
``RenderEngineVtkParams`` (the default: headless through EGL, no display needed) or
``RenderEngineGlParams`` (needs an X display, e.g. ``xvfb-run -a python -m ...``).
The rendered camera renders on demand: the servo samples it once per servo period, at
the instants the PCA feature samples its contour input, so the frame rate is the servo
rate and no frame of latency is added.
"""

from dataclasses import dataclass, field
from typing import ClassVar

from pydrake.common.schema import Transform
from pydrake.geometry import (
    LightParameter,
    RenderEngineGlParams,
    RenderEngineVtkParams,
    SceneGraph,
)
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.sensors import ApplyCameraConfig, RgbdSensor
from pydrake.systems.sensors import CameraConfig as DrakeCameraConfig

from systems.camera_model import PinholeCamera, look_at
from systems.ranges import Range, range_problems
from systems.supersampling import SUPERSAMPLING, AreaDownsampler

#: Camera intrinsics by name: (width, height, horizontal field of view in degrees).
CAMERA_PRESETS = {
    # The paper's Kinect V2 colour camera: 1920 x 1080, 84.1 x 53.8 deg.
    "kinect_v2": (1920, 1080, 84.1),
}
#: Near and far planes of the colour and depth cameras (m).
CLIPPING = (0.05, 5.0)
DEPTH_RANGE = (0.06, 4.9)


def _camera_light() -> RenderEngineVtkParams:
    """A point light at the camera: Drake's default directional light leaves faces that
    turn away from the optical axis pure black, which the vision would take for a cable."""
    return RenderEngineVtkParams(lights=[LightParameter(
        type="point", frame="camera", position=[0.0, 0.0, 0.0], intensity=1.0)])


@dataclass
class CameraConfig:
    """Eye-to-hand pinhole camera: intrinsics and a look-at pose (world frame, metres).
    ``preset`` (e.g. ``kinect_v2``) sets width, height and field of view by name;
    ``renderer_class`` the rendered camera's renderer (``!RenderEngineVtkParams {...}``
    or ``!RenderEngineGlParams {...}``, Drake's). ``supersampling`` s > 1: the renderer
    draws s x s samples per pixel and each pixel is their average, as a real sensor
    integrates the light over a pixel's area (``systems.supersampling``; the rendered
    camera only: the pinhole model is the same)."""

    preset: str = ""
    width: int = 640
    height: int = 480
    horizontal_fov_deg: float = 60.0
    position: list[float] = field(default_factory=lambda: [0.1, 0.0, 1.0])
    target: list[float] = field(default_factory=lambda: [0.1, 0.0, 0.0])
    up: list[float] = field(default_factory=lambda: [0.0, 1.0, 0.0])
    renderer_class: RenderEngineVtkParams | RenderEngineGlParams = field(
        default_factory=_camera_light)
    supersampling: int = 1

    RANGES: ClassVar[dict[str, Range]] = {
        "width": Range(16, 8192, "px"), "height": Range(16, 8192, "px"),
        "horizontal_fov_deg": Range(0, 179, "degrees", open_low=True),
        "position": Range(-100, 100, "m"), "target": Range(-100, 100, "m"),
        "up": Range(-1e3, 1e3, ""),
        "supersampling": Range(SUPERSAMPLING.start, SUPERSAMPLING.stop - 1,
                               "samples per pixel side"),
    }
    #: The most pixels a rendered frame may have (an image of RGBA bytes and its depth).
    MAX_PIXELS: ClassVar[int] = 4096 * 4096

    def intrinsics(self) -> tuple[int, int, float]:
        """(width, height, horizontal field of view in degrees)."""
        if self.preset:
            return CAMERA_PRESETS[self.preset]
        return self.width, self.height, self.horizontal_fov_deg

    def make_camera(self) -> PinholeCamera:
        return PinholeCamera.from_fov(*self.intrinsics(),
                                      look_at(self.position, self.target, self.up))

    @property
    def renderer(self) -> str:
        """"gl" or "vtk"."""
        return "gl" if isinstance(self.renderer_class, RenderEngineGlParams) else "vtk"

    def drake_config(self, name: str = "camera", depth: bool = False) -> DrakeCameraConfig:
        """The same camera as Drake's ``CameraConfig`` (colour, and depth with ``depth``:
        an RGB-D contour; published nowhere), rendering ``supersampling`` times the pixels
        per side (the same field of view: pixel edges at integers scale exactly)."""
        camera = self.make_camera()
        info, s = camera.camera_info(), self.supersampling
        return DrakeCameraConfig(
            width=s * info.width(), height=s * info.height(),
            focal=DrakeCameraConfig.FocalLength(x=s * info.focal_x(), y=s * info.focal_y()),
            center_x=s * info.center_x(), center_y=s * info.center_y(),
            clipping_near=CLIPPING[0], clipping_far=CLIPPING[1],
            z_near=DEPTH_RANGE[0], z_far=DEPTH_RANGE[1], X_PB=Transform(camera.X_WC),
            renderer_name=f"contour_servo_{self.renderer}", renderer_class=self.renderer_class,
            name=name, rgb=True, depth=depth, show_rgb=False, lcm_bus=NO_LCM)

    def problems(self) -> list[str]:
        if self.preset and self.preset not in CAMERA_PRESETS:
            return [f"camera preset must be one of {sorted(CAMERA_PRESETS)}, got "
                    f"{self.preset!r}"]
        vectors = (self.position, self.target, self.up)
        if any(len(v) != 3 for v in vectors):
            return ["camera position, target and up need 3 values each"]
        problems = range_problems(self, "camera.")
        if not problems and self.supersampling != int(self.supersampling):
            problems.append(f"camera supersampling must be a whole number, got "
                            f"{self.supersampling}")
        width, height, _ = self.intrinsics() if not problems else (0, 0, 0)
        rendered = width * height * self.supersampling ** 2
        if not problems and rendered > self.MAX_PIXELS:
            problems.append(f"camera {width} x {height} (x {self.supersampling} per side "
                            f"rendered) has more than {self.MAX_PIXELS} pixels (4096 x "
                            "4096): a rendered frame would not fit in memory")
        return problems


#: The LCM bus of systems that publish nothing here (a camera, the visualizer): a null
#: bus, so Drake adds no LCM publisher for them.
NO_LCM = "contour_servo_no_lcm"


def no_lcm_buses(builder: DiagramBuilder):
    """The ``LcmBuses`` of ``builder`` with only the null bus ``NO_LCM`` (once per
    builder)."""
    return ApplyLcmBusConfig({NO_LCM: None}, builder)


@dataclass(frozen=True)
class RenderedCamera:
    """The rendered camera's images at its nominal resolution: the RgbdSensor's own, or
    its supersampled ones averaged (``AreaDownsampler``)."""

    sensor: RgbdSensor
    color: OutputPort
    depth: OutputPort | None

    def color_image_output_port(self) -> OutputPort:
        return self.color

    def depth_image_32F_output_port(self) -> OutputPort:
        if self.depth is None:
            raise ValueError("this camera renders no depth image")
        return self.depth


def add_rendered_camera(builder: DiagramBuilder, config: CameraConfig, plant: MultibodyPlant,
                        scene_graph: SceneGraph, lcm_buses, name: str = "camera",
                        depth: bool = False) -> RenderedCamera:
    """An RgbdSensor fixed in the world at the camera's pose (eye-to-hand), from
    ``config.drake_config`` through Drake's ``ApplyCameraConfig``, its images averaged
    down when supersampled; ``lcm_buses``: the builder's (``no_lcm_buses``); ``depth``: it
    renders a depth image too (when read)."""
    ApplyCameraConfig(config.drake_config(name, depth), builder, lcm_buses=lcm_buses, plant=plant,
                      scene_graph=scene_graph)
    sensor = builder.GetMutableSubsystemByName(f"rgbd_sensor_{name}")
    color = sensor.color_image_output_port()
    depth_port = sensor.depth_image_32F_output_port() if depth else None
    if config.supersampling == 1:
        return RenderedCamera(sensor, color, depth_port)
    average = builder.AddNamedSystem(f"{name}_pixels", AreaDownsampler(
        config.supersampling, DEPTH_RANGE if depth else None))
    builder.Connect(color, average.get_color_image_input_port())
    if depth:
        builder.Connect(depth_port, average.get_depth_image_input_port())
        depth_port = average.get_depth_image_output_port()
    return RenderedCamera(sensor, average.get_color_image_output_port(), depth_port)
