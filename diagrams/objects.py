"""Held objects: their bodies in the plant and their contour models for the sensor."""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody, SpatialInertia, UnitInertia

from diagrams.scenario import RigidObjectConfig
from systems.contour_sensor import (
    ContourModel,
    planar_outline_model,
    rectangle_vertices,
    sample_closed_outline,
)

OBJECT_COLOR = [0.1, 0.3, 0.9, 1.0]  # uniformly coloured (blue), as in the paper


@dataclass
class HeldObject:
    body: RigidBody
    contour_model: ContourModel
    mass: float
    inertia_zz_about_grasp: float  # kg m^2, about the table normal through the grasp point


def add_rigid_object(plant: MultibodyPlant, config: RigidObjectConfig, gripper: RigidBody,
                     num_samples: int) -> HeldObject:
    """Weld a flat rigid box to ``gripper`` so that ``grasp_point`` is at the gripper origin.

    The contour model is the outline of the box's top face, sampled uniformly with
    ``num_samples`` points, ordered as the paper's closed-contour pipeline does.
    """
    instance = plant.AddModelInstance("object")
    L, W, T, m = config.length, config.width, config.thickness, config.mass
    body = plant.AddRigidBody("object", instance,
                              SpatialInertia(m, np.zeros(3), UnitInertia.SolidBox(L, W, T)))
    plant.RegisterVisualGeometry(body, RigidTransform(), Box(L, W, T), "object_visual",
                                 np.array(OBJECT_COLOR))
    grasp = np.asarray(config.grasp_point, dtype=float)
    plant.WeldFrames(gripper.body_frame(), body.body_frame(),
                     RigidTransform([-grasp[0], -grasp[1], 0.0]))
    outline = sample_closed_outline(rectangle_vertices(L, W), num_samples, grasp)
    model = planar_outline_model(int(body.index()), outline, 0.5 * T)
    return HeldObject(body, model, m, rigid_object_inertia_about_grasp(config))


def rigid_object_inertia_about_grasp(config: RigidObjectConfig) -> float:
    """Moment of inertia (kg m^2) of the plate about the table normal through the grasp."""
    grasp = np.asarray(config.grasp_point, dtype=float)
    m = config.mass
    return m * (config.length**2 + config.width**2) / 12.0 + m * float(grasp @ grasp)
