"""The scenario's occluder (``occluder: {...}``): a bar that crosses the camera's view
mid-run and stays (``systems.occluder``), drawn in Meshcat and seen by the rendered camera;
the projected sensor hides the samples behind it.

Measured in ``python -m benchmarks.reproduce occlusions`` (docs/results.md "Occlusions").
"""

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from pydrake.geometry import (
    Box,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
    PerceptionProperties,
    Rgba,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from systems.occluder import Occluder, OccluderPath
from systems.ranges import Range, range_problems

#: The bar's colour: a grey that no segmentation of the objects takes for theirs.
OCCLUDER_RGBA = np.array([0.55, 0.55, 0.6, 1.0])


@dataclass
class OccluderConfig:
    """A world-aligned box of ``size`` (m) whose centre moves from ``start`` to ``end``
    (world, m) during [``start_time``, ``start_time`` + ``duration``] (s of simulated time
    from the start of the run, the target's recording not counted), then stays."""

    size: list[float] = field(default_factory=lambda: [0.5, 0.04, 0.02])
    start: list[float] = field(default_factory=lambda: [0.0, -0.6, 0.35])
    end: list[float] = field(default_factory=lambda: [0.0, -0.1, 0.35])
    start_time: float = 0.5
    duration: float = 1.0

    RANGES: ClassVar[dict[str, Range]] = {
        "size": Range(0, 10, "m", open_low=True), "start": Range(-10, 10, "m"),
        "end": Range(-10, 10, "m"), "start_time": Range(0, 1e4, "s"),
        "duration": Range(0, 1e4, "s", open_low=True),
    }

    def problems(self) -> list[str]:
        if len(self.size) != 3 or len(self.start) != 3 or len(self.end) != 3:
            return ["occluder needs a size, a start and an end of 3 numbers each"]
        return range_problems(self, "occluder.")

    def camera_problems(self, camera_position) -> list[str]:
        """The camera inside the bar on its way (it would see nothing but the bar)."""
        half, camera = 0.5 * np.asarray(self.size), np.asarray(camera_position, dtype=float)
        start, end = np.asarray(self.start), np.asarray(self.end)
        along = np.linspace(0.0, 1.0, 101)[:, None]
        inside = np.all(np.abs(start + along * (end - start) - camera) <= half, axis=1)
        return ["occluder: the camera is inside the bar on its way from start to end"] \
            if inside.any() else []

    def path(self) -> OccluderPath:
        return OccluderPath(tuple(self.size), tuple(self.start), tuple(self.end),
                            self.start_time, self.duration)

    def add_to(self, builder: DiagramBuilder, scene_graph: SceneGraph) -> Occluder:
        """The bar in ``scene_graph`` (illustration and perception) and its ``Occluder``
        (its pose over time) driving it."""
        source = scene_graph.RegisterSource("occluder")
        frame = scene_graph.RegisterFrame(source, GeometryFrame("occluder"))
        geometry = GeometryInstance(RigidTransform(), Box(*self.size), "occluder")
        geometry.set_illustration_properties(MakePhongIllustrationProperties(OCCLUDER_RGBA))
        perception = PerceptionProperties()
        perception.AddProperty("phong", "diffuse", Rgba(*OCCLUDER_RGBA))
        geometry.set_perception_properties(perception)
        scene_graph.RegisterGeometry(source, frame, geometry)
        occluder = builder.AddNamedSystem("occluder", Occluder(self.path(), frame))
        builder.Connect(occluder.get_geometry_pose_output_port(),
                        scene_graph.get_source_pose_port(source))
        return occluder
