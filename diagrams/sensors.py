"""Contour sensors: the scenario kinds ``sensor: !Projected {}`` and
``sensor: !Rendered {tracking: ideal | marker}``.

Both start from the exact projection (``ProjectedContourSensor``, always in the
station: it is the ground truth and gives the known pixels the vision needs) and
add themselves to the station through ``add_to``, which returns the ports the
station exports.
"""

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import Demultiplexer, Multiplexer

from diagrams.rendering import DEPTH_RANGE, CameraConfig, add_rendered_camera
from diagrams.world import add_object_points
from systems.appearance import BLUE_HSV
from systems.contour_depth import (
    DEPTH_READINGS,
    CurveContourDepth,
    ImageContourDepth,
    PlaneContourDepth,
)
from systems.contour_extractor import (
    EDGES,
    END_TOLERANCE,
    EXTRACTION_METHODS,
    ContourExtractor,
    OpenContourExtractor,
)
from systems.contour_sensor import ProjectedContourSensor
from systems.marker_tracker import MarkerTracker
from systems.object_points import ShapePoints
from systems.occluded_centre_line import OccludedOpenContourExtractor
from systems.occluded_outline import OccludedContourExtractor
from systems.occluder import OccludedContour
from systems.segmentation import Segmentation

TRACKINGS = ("ideal", "marker")
OCCLUSION_SENSING = ("none", "depth")
#: px beyond the robot's occlusion radius a held end may lie from the segmented object
#: (the occluder's anti-aliased edge, the mask's opening).
OCCLUSION_MARGIN = 5.0


@dataclass
class SensorPorts:
    """What a sensor kind gives the station to export."""

    contour: OutputPort
    status: OutputPort
    extra: dict[str, OutputPort]  # e.g. color_image, marker_status


@dataclass
class Projected:
    """The paper's numerical-simulation sensor: the exact pinhole projection of the
    object's outline, sampled by Algorithm 2; like a camera, it does not see the samples
    outside the image (NaN, status contour_rejected) nor those the scenario's occluder
    hides (NaN, ``systems.occluder.OccludedContour``; the extra ``hidden_fraction``)."""

    kind: ClassVar[str] = "projected"
    #: alpha for a scenario switched to this sensor (the paper's)
    recommended_gain: ClassVar[float] = 0.01
    #: the smallest image motion it shows (px per point): any (exact floats)
    resolution_px: ClassVar[float] = 0.0
    #: the largest sample error (px) of a contour on its target (docs/results.md "The
    #: largest sample error"; the servo's ``max_sample_error_px`` when not set)
    max_sample_error_px: ClassVar[float] = 2.0

    def problems(self) -> list[str]:
        return []

    def add_to(self, builder: DiagramBuilder, world, camera_config: CameraConfig,
               projected: ProjectedContourSensor, period: float,
               gripper_occlusion_px: float, depth: bool = False) -> SensorPorts:
        del camera_config, period, gripper_occlusion_px, depth
        ports = SensorPorts(projected.get_visible_contour_output_port(),
                            projected.get_status_output_port(), {})
        if world.occluder is None:
            return ports
        occluded = add_occluded_contour(builder, world, projected)
        return SensorPorts(occluded.get_contour_output_port(), ports.status,
                           {"hidden_fraction": occluded.get_hidden_fraction_output_port()})

    @staticmethod
    def add_depth(builder: DiagramBuilder, world, ports: SensorPorts,
                  projected: ProjectedContourSensor, servo) -> SensorPorts:
        """The RGB-D contour: ``ports``' contour and each sample's exact depth (the
        plate's outline plane, ``PlaneContourDepth``; else the outline's polyline: a
        cable's centre line in space, a sponge's deformed top face, ``CurveContourDepth``)."""
        model = projected.contour_model
        heights = model.p_BQ[:, 2]
        if model.deformable_id is not None or np.unique(model.body_indices).size != 1 or \
                np.ptp(heights) > 0:  # not one plane of one body: the outline's points
            outline = add_object_points(builder, world.plant, ShapePoints.of_outline(model),
                                        "outline_points")
            depth = builder.AddNamedSystem("contour_depth", CurveContourDepth(
                projected.camera, servo.num_samples, servo.depth_weight, len(model.p_BQ),
                model.closed))
            builder.Connect(ports.contour, depth.get_contour_input_port())
            builder.Connect(outline.get_object_points_output_port(),
                            depth.get_outline_points_input_port())
            return dataclasses.replace(ports, contour=depth.get_rgbd_contour_output_port())
        depth = builder.AddNamedSystem("contour_depth", PlaneContourDepth(
            projected.camera, servo.num_samples, servo.depth_weight,
            int(model.body_indices[0]), RigidTransform([0.0, 0.0, float(heights[0])])))
        builder.Connect(ports.contour, depth.get_contour_input_port())
        builder.Connect(world.plant.get_body_poses_output_port(),
                        depth.get_body_poses_input_port())
        return dataclasses.replace(ports, contour=depth.get_rgbd_contour_output_port())


def add_occluded_contour(builder: DiagramBuilder, world,
                         projected: ProjectedContourSensor) -> OccludedContour:
    """The projected contour with the samples ``world``'s occluder hides NaN."""
    model = projected.contour_model
    outline = add_object_points(builder, world.plant, ShapePoints.of_outline(model),
                                "occluded_outline_points")
    occluded = builder.AddNamedSystem("occluded_contour", OccludedContour(
        projected.camera, model.num_samples, len(model.p_BQ), model.closed,
        world.occluder.path.half_extents))
    builder.Connect(projected.get_visible_contour_output_port(),
                    occluded.get_contour_input_port())
    builder.Connect(outline.get_object_points_output_port(),
                    occluded.get_outline_points_input_port())
    builder.Connect(world.occluder.get_pose_output_port(),
                    occluded.get_occluder_pose_input_port())
    return occluded


@dataclass
class Rendered:
    """Drake's ``RgbdSensor`` image (``camera.renderer_class``: VTK or GL), then the
    contour extractor (closed or open contours). ``tracking``: where the end-effector's pixel comes
    from, ``ideal`` (the projection of the grasp point, a perfect tracker) or
    ``marker`` (the green marker found in the image)."""

    kind: ClassVar[str] = "rendered"
    #: alpha for a scenario switched to this sensor: with the paper's 0.01 each step moves
    #: the contour less than the extraction noise and the loop stalls (docs/vision.md "Noise and
    #: the gain")
    recommended_gain: ClassVar[float] = 0.1
    #: the smallest image motion it shows (px per point): pixels flip at about half a pixel
    resolution_px: ClassVar[float] = 0.5
    #: the largest sample error (px) of a contour on its target (docs/results.md "The
    #: largest sample error"; the servo's ``max_sample_error_px`` when not set)
    max_sample_error_px: ClassVar[float] = 4.0
    tracking: str = "ideal"
    # How the object is segmented (systems/segmentation.py): "" = the renders' defaults
    # (a dark cable; a blue plate or sponge), or dark | bright | auto |
    # hsv:H1,S1,V1,H2,S2,V2 (closed contours: hsv only).
    segmentation: str = ""
    # Open contours: "mask" (the segmented blob's sides) or "geodesic" (the cheapest path
    # between the known ends; slower, for real light: docs/vision.md).
    extraction: str = "mask"
    # RGB-D: how the depth image is read at the contour (systems/contour_depth.py):
    # "nearest" in a 5 x 5 window, or "inward" (the object's own depths inside the
    # outline, extrapolated to it; across a cable's centre line).
    depth: str = "nearest"
    # The outline on the segmented pixels' boundary ("pixel") or moved onto the image's
    # edge ("subpixel": systems/subpixel.py; a cable's two sides, with extraction mask;
    # with camera.supersampling > 1, as a real sensor's pixels, docs/vision.md).
    edges: str = "pixel"
    # Which samples an occluder hides: "none" (every sample is the object's, the default)
    # or "depth" (closed contours: a depth discontinuity toward the camera at the outline,
    # or the image border, systems/occluded_outline.py; a cable, extraction mask: nearer
    # than its own depth along its last centre line, systems/occluded_centre_line.py; the
    # camera renders depth for it). The hidden samples are NaN: servo.occlusion complete
    # fills them.
    occlusions: str = "none"

    def problems(self) -> list[str]:
        if self.extraction not in EXTRACTION_METHODS:
            return [f"sensor extraction must be one of {EXTRACTION_METHODS}, got "
                    f"{self.extraction!r}"]
        if self.edges not in EDGES:
            return [f"sensor edges must be one of {EDGES}, got {self.edges!r}"]
        if self.depth not in DEPTH_READINGS:
            return [f"sensor depth must be one of {DEPTH_READINGS}, got {self.depth!r}"]
        if self.occlusions not in OCCLUSION_SENSING:
            return [f"sensor occlusions must be one of {OCCLUSION_SENSING}, got "
                    f"{self.occlusions!r}"]
        if self.tracking not in TRACKINGS:
            return [f"sensor tracking must be one of {TRACKINGS}, got {self.tracking!r}"]
        if self.segmentation:
            try:
                Segmentation.parse(self.segmentation)
            except ValueError as error:
                return [f"sensor {error}"]
        return []

    def add_to(self, builder: DiagramBuilder, world, camera_config: CameraConfig,
               projected: ProjectedContourSensor, period: float,
               gripper_occlusion_px: float, depth: bool = False) -> SensorPorts:
        """The rendered camera in ``world`` (``diagrams.world.World``) and the vision;
        ``depth``: the camera also renders a depth image (the extra ``depth_image``)."""
        occlusions = self.occlusions == "depth"
        rgbd = add_rendered_camera(builder, camera_config, world.plant, world.scene_graph,
                                   world.lcm_buses, depth=depth or occlusions)
        depth_image = rgbd.depth_image_32F_output_port() if depth or occlusions else None
        ports = self.add_extraction(builder, rgbd.color_image_output_port(),
                                    projected.get_grasp_point_output_port(),
                                    projected.get_end_points_output_port(),
                                    projected.contour_model.closed,
                                    projected.contour_model.num_samples, period,
                                    gripper_occlusion_px, projected.contour_model.start_rule,
                                    depth_image)
        if depth:
            ports.extra["depth_image"] = depth_image
        if world.occluder is not None:  # what the camera should find hidden
            ports.extra["true_hidden_fraction"] = add_occluded_contour(
                builder, world, projected).get_hidden_fraction_output_port()
        return ports

    def add_depth(self, builder: DiagramBuilder, world, ports: SensorPorts,
                  projected: ProjectedContourSensor, servo) -> SensorPorts:
        """The RGB-D contour: ``ports``' contour and the depth image (its extra
        ``depth_image``) at each sample (``add_image_depth``, read as ``depth`` says)."""
        del world
        return add_image_depth(builder, ports, projected.contour_model.closed, servo,
                               self.depth)

    def add_extraction(self, builder: DiagramBuilder, image: OutputPort,
                       grasp_pixel: OutputPort, end_points: OutputPort, closed: bool,
                       num_samples: int, period: float | None,
                       gripper_occlusion_px: float, start_rule: str,
                       depth_image: OutputPort | None = None) -> SensorPorts:
        """The vision on ``image`` (any image source: a render, a real camera): the
        contour extractor (closed or open), the marker tracker when ``tracking`` is
        ``marker``. ``grasp_pixel`` (closed) and ``end_points`` (open: clamp, gripper)
        are the ideal tracker's known pixels; the marker replaces the gripper's.
        ``gripper_occlusion_px``: how much of the held end the robot may hide;
        ``period``: of the frame tracking (None: none, see ``make_station``);
        ``start_rule``: where a closed contour's ordering starts; ``depth_image``: the
        same camera's (``occlusions: depth`` needs it)."""
        K = num_samples
        extra = {"color_image": image}
        if self.tracking == "marker":
            tracker = builder.AddNamedSystem("marker_tracker", MarkerTracker())
            builder.Connect(image, tracker.get_color_image_input_port())
            grasp_pixel = tracker.get_marker_point_output_port()
            extra["marker_status"] = tracker.get_status_output_port()
        segmentation = Segmentation.parse(self.segmentation) if self.segmentation else None
        if self.occlusions == "depth" and depth_image is None:
            raise ValueError("sensor occlusions depth needs the camera's depth image")
        if closed:
            if segmentation is not None and segmentation.mode != "hsv":
                raise ValueError("a closed contour is segmented by colour: sensor segmentation "
                                 "hsv:H1,S1,V1,H2,S2,V2")
            low, high = (segmentation.low, segmentation.high) if segmentation else BLUE_HSV
            if self.occlusions == "depth":
                extractor = builder.AddNamedSystem(
                    "contour_extractor", OccludedContourExtractor(
                        K, low, high, DEPTH_RANGE, period, start_rule=start_rule,
                        edges=self.edges))
                builder.Connect(depth_image, extractor.get_depth_image_input_port())
                extra["hidden_fraction"] = extractor.get_hidden_fraction_output_port()
                extra["object_outline"] = extractor.get_object_outline_output_port()
            else:
                extractor = builder.AddNamedSystem("contour_extractor", ContourExtractor(
                    K, low, high, start_rule=start_rule, edges=self.edges))
            builder.Connect(grasp_pixel, extractor.get_grasp_point_input_port())
        else:
            held_end = max(END_TOLERANCE, gripper_occlusion_px + OCCLUSION_MARGIN)
            if self.occlusions == "depth":
                extractor = builder.AddNamedSystem(
                    "contour_extractor", OccludedOpenContourExtractor(
                        K, DEPTH_RANGE, period, segmentation or Segmentation("dark"),
                        end_tolerance=(END_TOLERANCE, held_end), edges=self.edges))
                builder.Connect(depth_image, extractor.get_depth_image_input_port())
                extra["hidden_fraction"] = extractor.get_hidden_fraction_output_port()
            else:
                extractor = builder.AddNamedSystem("contour_extractor", OpenContourExtractor(
                    K, period, segmentation or Segmentation("dark"),
                    end_tolerance=(END_TOLERANCE, held_end), method=self.extraction,
                    edges=self.edges))
            # The two known ends: the clamp (fixed, where it was installed) and the
            # gripper (tracked).
            if self.tracking == "marker":
                ends = builder.AddNamedSystem("end_points", Multiplexer([2, 2]))
                clamp = builder.AddNamedSystem("clamp_pixel", Demultiplexer([2, 2]))
                builder.Connect(end_points, clamp.get_input_port())
                builder.Connect(clamp.get_output_port(0), ends.get_input_port(0))
                builder.Connect(grasp_pixel, ends.get_input_port(1))
                end_points = ends.get_output_port()
            builder.Connect(end_points, extractor.get_end_points_input_port())
        builder.Connect(image, extractor.get_color_image_input_port())
        return SensorPorts(extractor.get_contour_output_port(),
                           extractor.get_status_output_port(), extra)


def add_image_depth(builder: DiagramBuilder, ports: SensorPorts, closed: bool,
                    servo, reading: str) -> SensorPorts:
    """``ports`` with the RGB-D contour in place of the 2-D one: its contour and the depth
    image of its extra ``depth_image`` at each sample (``ImageContourDepth``: holes
    repaired or the frame rejected); the extra ``invalid_depths`` counts the samples
    without a valid depth. A rendered camera's, or one over LCM."""
    depth = builder.AddNamedSystem("contour_depth", ImageContourDepth(
        servo.num_samples, servo.depth_weight, closed, DEPTH_RANGE, reading=reading))
    builder.Connect(ports.contour, depth.get_contour_input_port())
    builder.Connect(ports.extra["depth_image"], depth.get_depth_image_input_port())
    extra = {**ports.extra, "invalid_depths": depth.get_invalid_depths_output_port()}
    return SensorPorts(depth.get_rgbd_contour_output_port(), ports.status, extra)
