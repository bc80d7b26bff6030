"""Meshcat visualisation of a scene: robot, table, object, camera and contours.

Drake's ``MeshcatVisualizer`` draws the plant. ``ContourVisualizer`` draws, as the
paper's figures do, the target contour (red, static line) and the current contour
(K small spheres whose poses are published every servo period, so that they are also
animated in a saved recording): yellow, not the paper's blue, which would vanish on
the blue plates and sponge (the debug frames draw it so too). Contours are pixels; for
display only they are back-projected through the simulated camera: an RGB-D contour with
its own depths (in 3-D, a tilted plate's outline where it is), a 2-D one onto the plane of
the object at rest.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Cylinder,
    GeometryConfigurationVector,
    Meshcat,
    Rgba,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort
from pydrake.visualization import ApplyVisualizationConfig, VisualizationConfig

from systems.camera_model import PinholeCamera

TARGET_RGBA = Rgba(0.9, 0.1, 0.1, 1.0)
CURRENT_RGBA = Rgba(1.0, 0.8, 0.0, 1.0)
_LIFT = 0.004  # m above the object's top, so contours are not hidden by it
CONTOURS_PATH = "contours"


def polyline(points, closed: bool) -> np.ndarray:
    """The rows of ``points`` (K x d) to draw as a line: a closed contour's first sample
    again at the end (joined to the last), an open one's as they are."""
    points = np.asarray(points, dtype=float)
    return np.vstack([points, points[:1]]) if closed and len(points) else points


def back_project(camera: PinholeCamera, contour: np.ndarray, height: float) -> np.ndarray:
    """World points (K, 3) on the plane z = height that project to the contour's pixels."""
    uv = np.asarray(contour, dtype=float).reshape(-1, 2)
    rays_C = np.column_stack([(uv[:, 0] - camera.cx) / camera.fx,
                              (uv[:, 1] - camera.cy) / camera.fy, np.ones(len(uv))])
    R_WC = camera.X_WC.rotation().matrix()
    origin = camera.X_WC.translation()
    rays_W = rays_C @ R_WC.T
    scale = (height - origin[2]) / rays_W[:, 2]
    return origin + rays_W * scale[:, None]


def contour_points(camera: PinholeCamera, contour: np.ndarray, height: float,
                   depth_weight: float | None = None) -> np.ndarray:
    """World points (K, 3) of a contour for display: an RGB-D one (``depth_weight`` given:
    u, v of K samples, then weight x depth) back-projected at its depths, a 2-D one onto
    the plane z = ``height``."""
    contour = np.asarray(contour, dtype=float)
    if depth_weight is None:
        return back_project(camera, contour, height)
    K = contour.size // 3
    uv, depth = contour[:2 * K].reshape(-1, 2), contour[2 * K:] / depth_weight
    points_C = np.column_stack([(uv[:, 0] - camera.cx) / camera.fx * depth,
                                (uv[:, 1] - camera.cy) / camera.fy * depth, depth])
    return points_C @ camera.X_WC.rotation().matrix().T + camera.X_WC.translation()


class ContourVisualizer(LeafSystem):
    """Publishes the current contour to Meshcat (as K spheres, animated in recordings).

    .. pydrake_system::

        name: ContourVisualizer
        input_ports:
        - contour
    """

    def __init__(self, meshcat: Meshcat, camera: PinholeCamera, num_samples: int,
                 height: float, period: float, prefix: str = CONTOURS_PATH,
                 depth_weight: float | None = None):
        """``depth_weight``: the contour is RGB-D (3K), drawn at its depths."""
        super().__init__()
        self._meshcat, self._camera, self._height = meshcat, camera, height + _LIFT
        self._prefix, self._depth_weight = prefix, depth_weight
        self._K = num_samples
        self._contour_port = self.DeclareVectorInputPort(
            "contour", (2 if depth_weight is None else 3) * num_samples)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        radius = 0.0035
        for j in range(num_samples):
            meshcat.SetObject(f"{prefix}/current/{j}", Sphere(radius), CURRENT_RGBA)

    def _publish(self, context):
        contour = self._contour_port.Eval(context)
        if not np.all(np.isfinite(contour)):
            return
        points = contour_points(self._camera, contour, self._height, self._depth_weight)
        t = context.get_time()
        for j, p in enumerate(points):
            self._meshcat.SetTransform(f"{self._prefix}/current/{j}", RigidTransform(p), t)


def add_camera_frame(meshcat: Meshcat, camera: PinholeCamera, path: str = "camera") -> None:
    """A small RGB triad (x, y, z = optical axis) at the camera pose."""
    length, radius = 0.08, 0.003
    # Cylinders lie along z; turn them onto x and y.
    turns = (RotationMatrix.MakeYRotation(np.pi / 2), RotationMatrix.MakeXRotation(-np.pi / 2),
             RotationMatrix())
    colors = (Rgba(1, 0, 0, 1), Rgba(0, 1, 0, 1), Rgba(0, 0, 1, 1))
    for axis, (turn, rgba) in enumerate(zip(turns, colors, strict=True)):
        offset = np.zeros(3)
        offset[axis] = 0.5 * length
        meshcat.SetObject(f"{path}/axis_{axis}", Cylinder(radius, length), rgba)
        meshcat.SetTransform(f"{path}/axis_{axis}", RigidTransform(turn, offset))
    # The field of view: lines from the optical centre to the image corners, 0.2 m deep.
    depth = 0.2
    corners = np.array([[(u - camera.cx) / camera.fx * depth, (v - camera.cy) / camera.fy * depth,
                         depth] for u, v in ((0, 0), (camera.width, 0),
                                             (camera.width, camera.height),
                                             (0, camera.height))])
    starts = np.vstack([np.zeros((4, 3)), corners])
    ends = np.vstack([corners, np.roll(corners, -1, axis=0)])
    meshcat.SetLineSegments(f"{path}/field_of_view", starts.T, ends.T, 2.0,
                            Rgba(0.1, 0.1, 0.1, 1))
    meshcat.SetObject(f"{path}/body", Box(0.06, 0.04, 0.03), Rgba(0.15, 0.15, 0.15, 1))
    meshcat.SetTransform(path, camera.X_WC)


def show_target_contour(meshcat: Meshcat, camera: PinholeCamera, target_contour,
                        contour_height: float, depth_weight: float | None = None,
                        closed: bool = True) -> None:
    """The target contour as a red line on the object's plane (an RGB-D one,
    ``depth_weight``: at its depths), joined round for a ``closed`` contour."""
    points = contour_points(camera, target_contour, contour_height + _LIFT, depth_weight)
    meshcat.SetLine(f"{CONTOURS_PATH}/target", polyline(points, closed).T, 3.0, TARGET_RGBA)


def add_visualization(builder: DiagramBuilder, world, config: VisualizationConfig,
                      meshcat: Meshcat, camera: PinholeCamera, contour_port: OutputPort,
                      period: float, contour_height: float,
                      depth_weight: float | None = None) -> None:
    """The plant of ``world`` (``diagrams.world.World``) in Meshcat through Drake's
    ``ApplyVisualizationConfig`` (``config``: the scenario's ``visualization``), plus the
    camera frame and ``contour_port`` (what the servo sees), drawn at ``contour_height``,
    the height of the observed outline (an RGB-D contour, ``depth_weight``: at its
    depths)."""
    ApplyVisualizationConfig(config, builder, lcm_buses=world.lcm_buses, plant=world.plant,
                             scene_graph=world.scene_graph, meshcat=meshcat)
    add_contour_visualizer(builder, meshcat, camera, contour_port, period, contour_height,
                           depth_weight)


def add_contour_visualizer(builder: DiagramBuilder, meshcat: Meshcat, camera: PinholeCamera,
                           contour_port: OutputPort, period: float,
                           contour_height: float, depth_weight: float | None = None) -> None:
    """The camera frame and the contour ``contour_port`` (without the plant: a real arm)."""
    add_camera_frame(meshcat, camera)
    # A viewpoint in front of and above the table, far enough back to see both the
    # camera (its frame and field of view) and the part of the table it looks at.
    below = camera.X_WC.translation() * [1.0, 1.0, 0.0]
    middle = 0.5 * (below + camera.X_WC.translation())
    meshcat.SetCameraPose(middle + [0.55, -0.95, 0.35], middle)
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)  # the world triad is not the camera's
    per_sample = 2 if depth_weight is None else 3
    viz = builder.AddNamedSystem("contour_visualizer", ContourVisualizer(
        meshcat, camera, contour_port.size() // per_sample, contour_height, period,
        depth_weight=depth_weight))
    builder.Connect(contour_port, viz.get_input_port())


class DeformableMeshVisualizer(LeafSystem):
    """Publishes a deformable body's surface to Meshcat as a triangle mesh every
    ``period`` (this Drake's ``MeshcatVisualizer`` skips deformable geometry).

    .. pydrake_system::

        name: DeformableMeshVisualizer
        input_ports:
        - deformable_configuration

    ``faces`` (F, 3) index the body's vertices. Live viewers see the mesh deform; a
    recording keeps the last mesh (Meshcat animates transforms, not geometry), the
    animated contour shows the deformation there.
    """

    def __init__(self, meshcat: Meshcat, geometry_id, faces: np.ndarray, period: float,
                 rgba: Rgba, path: str = "deformable/sponge"):
        super().__init__()
        self._meshcat, self._id, self._path, self._rgba = meshcat, geometry_id, path, rgba
        self._faces = np.asfortranarray(np.asarray(faces, dtype=np.int32).T)
        self._configuration_port = self.DeclareAbstractInputPort(
            "deformable_configuration", AbstractValue.Make(GeometryConfigurationVector()))
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._publish)

    def get_deformable_configuration_input_port(self):
        return self._configuration_port

    def _publish(self, context):
        positions = np.asarray(self._configuration_port.Eval(context).value(self._id))
        vertices = np.asfortranarray(positions.reshape(-1, 3).T)
        self._meshcat.SetTriangleMesh(self._path, vertices, self._faces, self._rgba)
