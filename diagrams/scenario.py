"""Typed scenario description, loadable from YAML (``yaml_load_typed``).

A scenario fixes everything a run depends on except the seed and the target
offset, which the script takes from the command line: a run is a pure function
of (scenario, seed, target offset, method).
"""


import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed

from diagrams.servo import ServoConfig
from systems.camera_model import PinholeCamera, look_at

SCENARIO_DIR = Path(__file__).parent / "scenarios"


@dataclass
class CameraConfig:
    """Eye-to-hand pinhole camera: intrinsics and a look-at pose (world frame, metres)."""

    width: int = 640
    height: int = 480
    horizontal_fov_deg: float = 60.0
    position: list[float] = field(default_factory=lambda: [0.1, 0.0, 1.0])
    target: list[float] = field(default_factory=lambda: [0.1, 0.0, 0.0])
    up: list[float] = field(default_factory=lambda: [0.0, 1.0, 0.0])

    def make_camera(self) -> PinholeCamera:
        return PinholeCamera.from_fov(self.width, self.height, self.horizontal_fov_deg,
                                      look_at(self.position, self.target, self.up))


@dataclass
class RigidObjectConfig:
    """A flat rigid plate lying in the table plane, held at ``grasp_point``."""

    shape: str = "box"
    length: float = 0.30  # along the object's x axis, m
    width: float = 0.10  # along its y axis, m
    thickness: float = 0.02  # m
    mass: float = 0.5  # kg
    grasp_point: list[float] = field(default_factory=lambda: [-0.12, 0.0])  # object frame, m


@dataclass
class GantryConfig:
    """Planar XY-theta gantry, position-controlled by the plant's PD actuators."""

    natural_frequency: float = 150.0  # rad/s of each joint's PD loop
    damping_ratio: float = 1.0
    carriage_mass: float = 2.0  # kg, each carriage


@dataclass
class Scenario:
    name: str = "box"
    robot: str = "gantry"
    object: RigidObjectConfig = field(default_factory=RigidObjectConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    servo: ServoConfig = field(default_factory=ServoConfig)
    gantry: GantryConfig = field(default_factory=GantryConfig)
    initial_pose: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # x, y, theta
    time_step: float = 1e-3  # plant, s
    settle_time: float = 1.0  # s, to reach the target pose when recording the target contour
    max_iterations: int = 3000  # servo iterations before giving up
    post_termination_iterations: int = 20  # iterations recorded after termination

    def validate(self) -> None:
        self.servo.validate()
        problems = []
        if self.robot not in ("gantry",):
            problems.append(f"robot must be 'gantry', got {self.robot!r}")
        if self.object.shape not in ("box",):
            problems.append(f"object shape must be 'box', got {self.object.shape!r}")
        if not (self.object.length > 0 and self.object.width > 0 and self.object.thickness > 0
                and self.object.mass > 0):
            problems.append("object dimensions and mass must be > 0")
        if len(self.object.grasp_point) != 2 or len(self.initial_pose) != 3:
            problems.append("grasp_point needs 2 values, initial_pose 3 (x, y, theta)")
        if not 0 < self.time_step <= self.servo.period:
            problems.append("time_step must be > 0 and no longer than the servo period")
        if self.max_iterations <= self.servo.window_size:
            problems.append("max_iterations must exceed the M initialisation iterations")
        if self.settle_time <= 0 or self.post_termination_iterations < 0:
            problems.append("settle_time must be > 0 and post_termination_iterations >= 0")
        if problems:
            raise ValueError(f"invalid scenario {self.name!r}: " + "; ".join(problems))

    @property
    def object_length(self) -> float:
        """Characteristic length that scales the initial random motions."""
        return float(self.object.length)

    def initial_pose_array(self) -> np.ndarray:
        return np.asarray(self.initial_pose, dtype=float)


def builtin_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def load_scenario(name_or_path: str) -> Scenario:
    """A built-in scenario by name (see ``builtin_scenarios()``) or a YAML file path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = SCENARIO_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        raise FileNotFoundError(
            f"no scenario {name_or_path!r}: built-in scenarios are {builtin_scenarios()}, "
            "or give the path of a YAML file")
    scenario = yaml_load_typed(schema=Scenario, filename=str(path))
    scenario.validate()
    return scenario


def scenario_as_dict(scenario: Scenario) -> dict:
    return dataclasses.asdict(scenario)
