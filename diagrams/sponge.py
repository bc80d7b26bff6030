"""The sponge: the scenario kind ``object: !Sponge {...}``, a deformable FEM body.

A kitchen sponge, length x width x thickness (default 12 x 8 x 3 cm), simulated by
Drake's ``DeformableModel`` (linear elements, SAP): its tetrahedral mesh is generated
here (``diagrams.sponge_mesh``, ``cells`` per side) or read from a VTK file. It rests
on the table (the kind adds the table's collision box: a rigid ``HalfSpace`` does not
touch deformables) with friction; the gripper holds one end, a fixed constraint on
the vertices between its jaws (``DeformableModel.AddFixedConstraint``); a clamp can
hold the other end to the table (``clamp_point``; empty: the far end is free).

Material (defaults): polyurethane kitchen-sponge foam. Young's modulus E = 30 kPa:
open-cell flexible PU foams of 20-60 kg/m^3 have E of about 10-100 kPa in compression
(Gibson & Ashby, Cellular Solids, 2nd ed., 1997: E ~ E_s (rho / rho_s)^2, with solid
PU E_s ~ 45 MPa and rho_s ~ 1200 kg/m^3, gives 30 kPa at 50 kg/m^3); Poisson's ratio
0.3 (Gibson & Ashby: ~1/3 for open cells); density 50 kg/m^3 (a sponge of 12 x 8 x
3 cm weighs ~14 g). Rayleigh damping makes the sponge settle within a servo period
(quasi-static, as the cable's springs do).

The contour is the outline of the deformed top face: its boundary vertices, projected
by the camera model and sampled by Algorithm 2 like every other object (closed contour,
ordered from the ray grasp point -> centroid).
"""

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    GeometryInstance,
    MakePhongIllustrationProperties,
    Mesh,
    PerceptionProperties,
    ProximityProperties,
    Rgba,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.fem import DeformableBodyConfig, MaterialModel
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import Frame

from diagrams.objects import HeldObject, LyingFlat
from diagrams.sponge_mesh import (
    boundary_faces,
    box_tetrahedra,
    check_mesh,
    read_vtk,
    top_outline,
    write_vtk,
)
from diagrams.visualization import DeformableMeshVisualizer
from systems.appearance import OBJECT_RGBA, TOOL_RGBA
from systems.contour_sensor import ContourModel
from systems.gripper_pose import pose_to_transform
from systems.object_points import ShapePoints
from systems.pose_space import PLANAR, SPATIAL
from systems.ranges import Range, range_problems

MATERIALS = {"corotated": MaterialModel.kCorotated, "linear": MaterialModel.kLinear,
             "linear_corotated": MaterialModel.kLinearCorotated,
             "neo_hookean": MaterialModel.kNeoHookean}
#: The sponge's bottom rests this far above the table at the start (it settles on it).
SPONGE_CLEARANCE = 2e-4  # m
TABLE_COLLISION_SIZE = (2.0, 2.0, 0.05)
BOX_MARGIN = 1e-6  # m


def cache_directory() -> Path:
    """This user's cache of generated files: ``$XDG_CACHE_HOME/contour_servo``, else
    ``~/.cache/contour_servo`` (not a fixed folder in /tmp, which users share)."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "contour_servo"


@dataclass
class Sponge(LyingFlat):
    """A deformable sponge (see the module's docstring for the material's sources)."""

    kind: ClassVar[str] = "sponge"
    clearance: ClassVar[float] = SPONGE_CLEARANCE
    held_part: ClassVar[str] = "the sponge"
    length: float = 0.12  # m, along the object's x axis
    width: float = 0.08  # m
    thickness: float = 0.03  # m
    youngs_modulus: float = 3.0e4  # Pa
    poissons_ratio: float = 0.3
    mass_density: float = 50.0  # kg/m^3
    material: str = "corotated"  # corotated | linear | linear_corotated | neo_hookean
    mass_damping: float = 30.0  # 1/s, Rayleigh alpha
    stiffness_damping: float = 0.005  # s, Rayleigh beta
    friction: float = 0.8  # with the table (and whatever it touches)
    cells: list[int] = field(default_factory=lambda: [4, 3, 1])  # mesh cells along x, y, z
    mesh_file: str = ""  # an ASCII VTK tetrahedral mesh instead (object frame, metres)
    grasp_point: list[float] = field(default_factory=lambda: [-0.04, 0.0])  # object frame
    grasp_length: float = 0.02  # m along x between the jaws (the whole width and height)
    # Where the jaws hold the sponge (object frame, m); empty: at the grasp point. Else
    # the gripper holds a handle (drawn in the tool's colour) from the grasp point to the
    # jaws, as a plate's handle: an arm holding the sponge inside its outline would hide
    # it from a camera above.
    jaws_point: list[float] = field(default_factory=list)
    # The far end clamped to the table: a box of clamp_length along x centred here
    # (object frame, m); empty: the far end is free.
    clamp_point: list[float] = field(default_factory=lambda: [0.04, 0.0])
    clamp_length: float = 0.02

    RANGES: ClassVar[dict[str, Range]] = {
        "length": Range(0, 1, "m", open_low=True),
        "width": Range(0, 1, "m", open_low=True),
        "thickness": Range(0, 0.5, "m", open_low=True),
        "youngs_modulus": Range(1e2, 1e8, "Pa: stiffer than a hard rubber the FEM step "
                                          "cannot resolve"),
        "poissons_ratio": Range(0, 0.499, "below incompressible", open_low=True),
        "mass_density": Range(1, 1e4, "kg/m^3"),
        "mass_damping": Range(0, 1e4, "1/s"),
        "stiffness_damping": Range(0, 1, "s"),
        "friction": Range(0, 10, ""),
        "cells": Range(1, 64, "cells per side"),
        "grasp_length": Range(0, 1, "m", open_low=True),
        "clamp_length": Range(0, 1, "m", open_low=True),
    }
    #: FEM vertices beyond which a servo iteration costs minutes (measured: 468 vertices
    #: about 1.5 s per 1/30 s simulated; docs/scene.md).
    MAX_VERTICES: ClassVar[int] = 3000

    def payload(self) -> tuple[float, float]:
        """A 14 g sponge: negligible against the robot's gains."""
        return 0.0, 0.0

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The sponge as it rests: one length x width rectangle (centre xy, size xy)."""
        return [(np.zeros(2), np.array([self.length, self.width]))]

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (object frame: centred, z from -thickness/2) and tetrahedra."""
        if self.mesh_file:
            vertices, tets = read_vtk(Path(self.mesh_file))
        else:
            vertices, tets = box_tetrahedra([self.length, self.width, self.thickness],
                                            self.cells)
        check_mesh(vertices, tets, self.mesh_file or "the generated sponge mesh")
        return vertices, tets

    @property
    def jaws(self) -> list[float]:
        """Where the jaws hold the sponge (object frame)."""
        return list(self.jaws_point or self.grasp_point)

    def _box_vertices(self, vertices: np.ndarray, centre, length: float) -> np.ndarray:
        """Indices of the vertices in the box ``length`` long along x around ``centre``
        (x, y), through the whole width and thickness."""
        inside = np.abs(vertices[:, 0] - centre[0]) <= 0.5 * length + 0.25 * BOX_MARGIN
        return np.flatnonzero(inside)

    def problems(self) -> list[str]:
        problems = range_problems(self, "object.")
        if problems:
            return problems
        if self.material not in MATERIALS:
            return [f"sponge material must be one of {sorted(MATERIALS)}, got "
                    f"{self.material!r}"]
        if not (self.mass_damping >= 0 and self.stiffness_damping >= 0 and self.friction >= 0):
            return ["sponge damping coefficients and friction must be >= 0"]
        if len(self.cells) != 3:
            return [f"sponge cells needs 3 counts (x, y, z), got {self.cells}"]
        vertices = int(np.prod(np.add(self.cells, 1)))
        if not self.mesh_file and vertices > self.MAX_VERTICES:
            return [f"sponge cells {self.cells} make {vertices} FEM vertices, more than "
                    f"{self.MAX_VERTICES} (an iteration would cost minutes)"]
        if len(self.grasp_point) != 2 or len(self.clamp_point) not in (0, 2) or \
                len(self.jaws_point) not in (0, 2):
            return ["sponge grasp_point needs 2 values, clamp_point and jaws_point 2 or none"]
        try:
            vertices, tets = self.mesh()
            top_outline(vertices, tets)
        except ValueError as error:
            return [str(error).splitlines()[0]]
        if len(self._box_vertices(vertices, self.jaws, self.grasp_length)) == 0:
            return [f"the sponge's grasp box ({self.grasp_length} m around "
                    f"{self.jaws}) captures no mesh vertex: move it onto the sponge"]
        if self.clamp_point and len(self._box_vertices(
                vertices, self.clamp_point, self.clamp_length)) == 0:
            return [f"the sponge's clamp box ({self.clamp_length} m around "
                    f"{self.clamp_point}) captures no mesh vertex"]
        return []

    def mesh_path(self) -> Path:
        """The mesh as a VTK file Drake reads (generated meshes: cached by content)."""
        if self.mesh_file:
            return Path(self.mesh_file)
        vertices, tets = self.mesh()
        key = hashlib.sha1(vertices.tobytes() + tets.tobytes()).hexdigest()[:16]
        path = cache_directory() / "meshes" / f"sponge_{key}.vtk"
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            staging = path.with_suffix(f".{os.getpid()}.{id(self)}.tmp")
            write_vtk(staging, vertices, tets)
            staging.replace(path)
        return path

    def config(self) -> DeformableBodyConfig:
        config = DeformableBodyConfig()
        config.set_youngs_modulus(self.youngs_modulus)
        config.set_poissons_ratio(self.poissons_ratio)
        config.set_mass_density(self.mass_density)
        config.set_material_model(MATERIALS[self.material])
        config.set_mass_damping_coefficient(self.mass_damping)
        config.set_stiffness_damping_coefficient(self.stiffness_damping)
        return config

    def register(self, plant: MultibodyPlant, X_WS: RigidTransform):
        """The sponge's deformable body in ``plant``, its reference mesh at ``X_WS``
        (object frame in the world), blue, with friction; returns its DeformableBodyId."""
        geometry = GeometryInstance(X_WS, Mesh(str(self.mesh_path())), "sponge")
        proximity = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(self.friction, self.friction),
                           properties=proximity)
        geometry.set_proximity_properties(proximity)
        # Illustration: Meshcat; perception: the rendered camera (RenderEngineVtk).
        illustration = MakePhongIllustrationProperties(OBJECT_RGBA)
        # Drake's MeshcatVisualizer cannot draw a volume mesh (it warned about mesh file
        # types on every replay): it skips geometry accepted by another visualizer, and
        # DeformableMeshVisualizer draws the deforming surface instead.
        illustration.AddProperty("meshcat", "accepting", "deformable_mesh_visualizer")
        geometry.set_illustration_properties(illustration)
        perception = PerceptionProperties()
        perception.AddProperty("phong", "diffuse", Rgba(*OBJECT_RGBA))
        geometry.set_perception_properties(perception)
        return plant.mutable_deformable_model().RegisterDeformableBody(geometry, self.config(),
                                                                       1.0)

    def add_to(self, plant: MultibodyPlant, gripper: Frame, num_samples: int,
               initial_pose) -> HeldObject:
        """The sponge in ``plant`` where the gripper at ``initial_pose`` holds it, the
        table's collision box, the jaws' and the clamp's fixed constraints."""
        friction = CoulombFriction(self.friction, self.friction)
        table = ProximityProperties()
        AddContactMaterial(friction=friction, properties=table)
        plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform([0, 0, -0.5 * TABLE_COLLISION_SIZE[2]]),
            Box(*TABLE_COLLISION_SIZE), "table_collision", table)
        initial_pose = np.asarray(initial_pose, dtype=float)
        grasp = np.asarray(self.grasp_point, dtype=float)
        # Object frame S from the gripper frame G: the grasp point at G's origin.
        X_GS = RigidTransform([-grasp[0], -grasp[1], 0.0])
        X_WG = pose_to_transform(initial_pose, self.rest_height(),
                                 SPATIAL if initial_pose.size == SPATIAL.size else PLANAR)
        X_WS = X_WG.multiply(X_GS)
        model = plant.mutable_deformable_model()
        body = self.register(plant, X_WS)
        # The boxes a hair longer than their nominal length, so that vertices on their
        # faces count as inside, as ``problems`` counts them.
        jaws = Box(self.grasp_length + BOX_MARGIN, 2.0 * self.width, 2.0 * self.thickness)
        X_BG = gripper.GetFixedPoseInBodyFrame()
        X_GJ = X_GS.multiply(RigidTransform([self.jaws[0], self.jaws[1], 0.0]))  # the jaws
        model.AddFixedConstraint(body, gripper.body(), X_BG.multiply(X_GS), jaws,
                                 X_BG.multiply(X_GJ))
        reach = X_GJ.translation()[:2]
        if np.linalg.norm(reach) > 1e-9 and plant.geometry_source_is_registered():
            # The handle: from the grasp point to the jaws' far side, 1 cm thick.
            length = np.linalg.norm(reach) - 0.5 * self.grasp_length
            direction = reach / np.linalg.norm(reach)
            plant.RegisterVisualGeometry(
                gripper.body(), X_BG.multiply(RigidTransform(
                    RotationMatrix.MakeZRotation(np.arctan2(direction[1], direction[0])),
                    [*(0.5 * length * direction), 0.0])),
                Box(length, 0.02, 0.01), "sponge_handle_visual", TOOL_RGBA)
        if self.clamp_point:
            clamp = Box(self.clamp_length + BOX_MARGIN, 2.0 * self.width, 2.0 * self.thickness)
            X_WC = X_WS.multiply(RigidTransform([self.clamp_point[0], self.clamp_point[1], 0.0]))
            model.AddFixedConstraint(body, plant.world_body(), X_WS, clamp, X_WC)
            below = X_WC.translation()[2] - 0.5 * self.thickness  # the clamp's underside
            if below > 0.01 and plant.geometry_source_is_registered():  # lifted: on a post
                base = X_WC.translation()
                plant.RegisterVisualGeometry(
                    plant.world_body(), RigidTransform([base[0], base[1], 0.5 * below]),
                    Box(self.clamp_length, 0.5 * self.width, below), "sponge_post_visual",
                    TOOL_RGBA)
        vertices, tets = self.mesh()
        outline = top_outline(vertices, tets)
        p_WQ = (vertices[outline] @ X_WS.rotation().matrix().T) + X_WS.translation()
        # The grasp point on the top face, in the gripper's body.
        p_BG = X_BG.multiply(np.array([0.0, 0.0, 0.5 * self.thickness]))
        geometry_id = model.GetGeometryId(body)

        def visualize(builder, plant, meshcat, period):
            drawn = builder.AddNamedSystem("sponge_visualizer", DeformableMeshVisualizer(
                meshcat, geometry_id, boundary_faces(tets), period, Rgba(*OBJECT_RGBA)))
            builder.Connect(plant.get_deformable_body_configuration_output_port(),
                            drawn.get_deformable_configuration_input_port())

        # Its shape: every vertex of the top face (the outline and the face's inside).
        top = np.flatnonzero(vertices[:, 2] >= vertices[:, 2].max() - 1e-6)
        return HeldObject(None, ContourModel(
            np.zeros(len(outline), dtype=int), p_WQ, True, num_samples,
            int(gripper.body().index()), p_BG, deformable_id=geometry_id,
            deformable_vertices=outline), visualize=visualize, shape_points=ShapePoints(
                np.zeros(len(top), dtype=int), vertices[top], geometry_id, top))
