"""Typed scenario description, loadable from YAML (``yaml_load_typed``).

A scenario fixes everything a run depends on except the seed and the target
offset, which the script takes from the command line: a run is a pure function
of (scenario, seed, target offset).

Robot, object, sensor and driver are tagged unions (Drake YAML's ``!Tag``), each
kind a dataclass in its own module that adds itself to the station::

    robot: !Gantry {}                     # or !Arm {model: lwr4, base_position: [...]}
    object: !Box {length: 0.3}            # or !LPlate, !Cable, !Sponge {...}
    sensor: !Rendered {tracking: marker}  # or !Projected {}
    driver: !Simulated {}                 # or !Lcm {...} (a real arm)

A file may name a ``base`` scenario (a built-in name, or a path relative to the
file): it is loaded first and the file overlays it (``yaml_load_typed(...,
defaults=base)``), so shared blocks are written once.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydrake.common.yaml import yaml_dump_typed, yaml_load, yaml_load_typed
from pydrake.lcm import DrakeLcmParams
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.visualization import VisualizationConfig

from diagrams.cable import Cable
from diagrams.cable_3d import Cable3d
from diagrams.gantry import SPATIAL_NEEDS_AN_ARM, Gantry
from diagrams.hardware import Lcm, lcm_bus_problems
from diagrams.kuka_arm import Arm, ContactArm
from diagrams.objects import Box, LPlate
from diagrams.occluder import OccluderConfig
from diagrams.overrides import (
    MAX_YAML_BYTES,
    YAML_SHAPE_ERRORS,
    Override,
    apply_overrides,
    shape_error_text,
)
from diagrams.profiles import PROFILES, profile_overrides
from diagrams.rendering import NO_LCM, CameraConfig
from diagrams.sensors import Projected, Rendered
from diagrams.simulated import Simulated
from diagrams.sponge import Sponge
from systems.contour_sampling import START_RULES
from systems.gripper_pose import pose_to_transform
from systems.pose_space import (
    SPATIAL,
    normalized_quaternion,
    quaternion_product,
    rpy_quaternion,
)
from systems.ranges import Range, range_problems
from systems.servo_config import SERVO_METHODS, ServoConfig, method_problems
from systems.termination import noise_allowance
from systems.workspace import PlanarWorkspace, SpatialWorkspace

# The built-in scenarios: package data of this package (in a clone and in a wheel).
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
ESTIMATOR_POSES = ("commanded", "measured")
MAX_NAME = 100  # characters of a scenario's name
#: Plant steps: the shortest one, and the most in one servo period (what a run can afford).
MIN_TIME_STEP = 1e-5  # s
MAX_STEPS_PER_PERIOD = 1000
ROBOTS = {"gantry": Gantry, "arm": Arm}
#: The object kinds a spatial servo moves and an RGB-D contour is measured on (the rigid
#: plates, the cable in space, the sponge).
SPATIAL_OBJECTS = ("box", "l_shape", "cable_3d", "sponge")
SENSORS = {"projected": Projected, "rendered": Rendered}


@dataclass
class WorkspaceConfig:
    """Where the servo may command the robot: commands are clamped into it (and flagged).
    Planar servos: a box of poses (x, y, theta). Spatial ones (servo.motion_dimension 6):
    a box of gripper positions (x, y, z), a largest tilt from the initial orientation's
    vertical, and a range of yaw (the twist about world z) about the initial one."""

    # Default: what the LWR (base at x = -0.55 m) reaches with the tool down; the gantry
    # reaches more.
    lower: list[float] = field(default_factory=lambda: [-0.3, -0.3, -1.5])  # x, y, theta | z
    upper: list[float] = field(default_factory=lambda: [0.15, 0.3, 2.0])
    max_tilt: float = 0.6  # rad, spatial only
    yaw_lower: float = -1.5  # rad from the initial yaw, spatial only
    yaw_upper: float = 1.5

    RANGES: ClassVar[dict[str, Range]] = {
        "max_tilt": Range(0, np.pi, "rad from the initial orientation", open_low=True),
        "yaw_lower": Range(-np.pi, np.pi, "rad from the initial yaw"),
        "yaw_upper": Range(-np.pi, np.pi, "rad from the initial yaw"),
    }

    def problems(self, spatial: bool = False) -> list[str]:
        lower, upper = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lower.shape != (3,) or upper.shape != (3,) or np.any(np.isnan(lower)) or \
                np.any(np.isnan(upper)) or np.any(lower >= upper):
            axes = "x, y, z" if spatial else "x, y, theta"
            return [f"workspace lower/upper need 3 numbers each ({axes}; not NaN, "
                    ".inf allowed: unbounded), lower < upper"]
        problems = range_problems(self, "workspace.")
        if not self.yaw_lower < self.yaw_upper:
            problems.append("workspace yaw_lower must be below yaw_upper")
        return problems

    def contains(self, pose) -> bool:
        pose = np.asarray(pose, dtype=float)
        return bool(np.all(pose >= self.lower) and np.all(pose <= self.upper))


def _default_visualization() -> VisualizationConfig:
    """The plant's illustration in Meshcat at the servo's frame rate, nothing else (no
    proximity geometry, contact forces or inertia), and no LCM."""
    return VisualizationConfig(lcm_bus=NO_LCM, publish_period=1.0 / 30.0,
                               publish_proximity=False, publish_contacts=False,
                               publish_inertia=False)


#: The choices of Drake's MultibodyPlantConfig (multibody/plant/multibody_plant_config.h).
PLANT_CHOICES = {"contact_model": ("point", "hydroelastic", "hydroelastic_with_fallback"),
                 "discrete_contact_approximation": ("", "tamsi", "sap", "similar", "lagged"),
                 "contact_surface_representation": ("triangle", "polygon")}


def _plant_problems(plant: MultibodyPlantConfig) -> list[str]:
    """The plant config's values Drake would refuse when the station is built."""
    problems = [f"plant.{name} must be one of {choices}, got {getattr(plant, name)!r}"
                for name, choices in PLANT_CHOICES.items() if getattr(plant, name) not in choices]
    for name in ("penetration_allowance", "stiction_tolerance"):
        value = getattr(plant, name)
        if not (np.isfinite(value) and 0 < value <= 1):
            problems.append(f"plant.{name} must be in (0, 1], got {value}")
    return problems


def _default_plant_config() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap")


@dataclass
class Scenario:
    name: str = "box"
    base: str = ""  # the scenario this one overlays ("" = none)
    # "default" (ours) or "paper": everything the paper does, nothing beyond it
    # (diagrams/profiles.py; laid over the file, under every flag and --set).
    profile: str = "default"
    # pca-inverse | pca-direct | pca-broyden | fourier | moments (the CLI may override)
    method: str = "pca-inverse"
    robot: Gantry | Arm = field(default_factory=Gantry)
    object: Box | LPlate | Cable | Sponge | Cable3d = field(default_factory=Box)
    sensor: Projected | Rendered = field(default_factory=Projected)
    driver: Simulated | Lcm = field(default_factory=Simulated)
    # The poses the interaction-matrix estimator pairs with the contours: "commanded"
    # (the paper: r_{i+1} = r_i + dr_i) or "measured" (the gripper's actual pose).
    estimator_pose: str = "commanded"
    contour_noise_px: float = 0.0  # std of white Gaussian noise on each contour coordinate
    # Where a closed contour's ordering starts: "ray" (the paper: the ray grasp point ->
    # centroid leaves the outline) or "harmonic" (smooth: systems/contour_sampling.py).
    contour_start: str = "ray"
    camera: CameraConfig = field(default_factory=CameraConfig)
    servo: ServoConfig = field(default_factory=ServoConfig)
    workspace: WorkspaceConfig = field(default_factory=WorkspaceConfig)
    plant: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    # The plant in Meshcat (--meshcat, --record): Drake's VisualizationConfig; the
    # simulation publishes no LCM (its lcm_bus is a null bus).
    visualization: VisualizationConfig = field(default_factory=_default_visualization)
    # LCM buses by name (Drake's DrakeLcmParams; null: none), for a driver: !Lcm.
    lcm_buses: dict[str, DrakeLcmParams | None] = field(
        default_factory=lambda: {"default": DrakeLcmParams()})
    # Rigid objects: the gripper's initial pose, planar (x, y, theta) or, for a spatial
    # servo (servo.motion_dimension 6), (x, y, z, roll, pitch, yaw) of the gripper frame
    # (z up when the tool points down: roll = pitch = 0 holds a plate flat).
    initial_pose: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # The target: the initial pose moved by this offset, unless the script is given one:
    # planar (dx, dy, dtheta; m, rad); spatial (dx, dy, dz, droll, dpitch, dyaw): the
    # position moved by (dx, dy, dz), the orientation turned by RollPitchYaw(droll, dpitch,
    # dyaw) in the world frame.
    target_offset: list[float] = field(default_factory=lambda: [-0.08, 0.04, 0.5])
    # A second arm fixed in the workspace, the contact of "move and shape" (None: none).
    contact_arm: ContactArm | None = None
    # A bar that crosses the camera's view mid-run and stays (None: none;
    # diagrams/occluder.py): the projected sensor hides the samples behind it.
    occluder: OccluderConfig | None = None
    settle_time: float = 1.0  # s, to reach the target pose when recording the target contour
    max_iterations: int = 3000  # servo iterations before giving up
    post_termination_iterations: int = 20  # iterations recorded after termination

    RANGES: ClassVar[dict[str, Range]] = {
        "contour_noise_px": Range(0, 100, "px per coordinate"),
        "initial_pose": Range(-10, 10, "m and rad"),
        "target_offset": Range(-2 * np.pi, 2 * np.pi, "m and rad from the initial pose"),
        "settle_time": Range(0, 60, "s", open_low=True),
        "max_iterations": Range(2, 100000, "servo iterations"),
        "post_termination_iterations": Range(0, 10000, "iterations"),
    }

    def problems(self) -> list[str]:
        spatial = self.servo.motion_dimension == 6
        if not (isinstance(self.name, str) and 0 < len(self.name) <= MAX_NAME and
                self.name.isprintable()):
            return [f"name must be one printable line of 1 to {MAX_NAME} characters (it "
                    f"titles the results), got {len(str(self.name))} characters"]
        problems = [*self.servo.problems(), *self.robot.problems(), *self.object.problems(),
                    *self.sensor.problems(), *self.driver.problems(self.robot),
                    *self.camera.problems(), *self.workspace.problems(spatial)]
        if self.method not in SERVO_METHODS:
            problems.append(f"method must be one of {sorted(SERVO_METHODS)}, got "
                            f"{self.method!r}")
        elif not self.servo.problems():
            problems += method_problems(self.servo, self.method, self.object.closed_contour)
        if self.contour_start not in START_RULES:
            problems.append(f"contour_start must be one of {START_RULES}, got "
                            f"{self.contour_start!r}")
        problems += range_problems(self, "")
        if self.estimator_pose not in ESTIMATOR_POSES:
            problems.append(f"estimator_pose must be one of {ESTIMATOR_POSES}, got "
                            f"{self.estimator_pose!r}")
        elif self.estimator_pose == "measured" and not spatial and \
                not self.workspace.problems() and not (
                -np.pi < self.workspace.lower[2] and self.workspace.upper[2] < np.pi):
            problems.append("estimator_pose 'measured' reads the gripper's yaw in (-pi, pi]: "
                            "keep the workspace's theta range inside it")
        segmentation = getattr(self.sensor, "segmentation", "")
        if segmentation and self.object.closed_contour and not segmentation.startswith("hsv:"):
            problems.append("a closed contour is segmented by colour: sensor segmentation "
                            "hsv:H1,S1,V1,H2,S2,V2")
        if getattr(self.sensor, "tracking", "ideal") == "marker" and \
                not getattr(self.robot, "marker_visible", True):
            problems.append(
                "marker tracking on the arm needs an L-shaped tool (|robot.tool_reach| >= "
                "0.07 m): from above, the LWR's wrist hides the marker on a straight tool")
        problems += self._pose_problems(spatial)
        if self.servo.rgbd:
            problems += self._rgbd_problems()
        if self.contact_arm is not None:
            problems += self.contact_arm.problems()
        if self.occluder is not None:
            problems += self.occluder.problems() or self.occluder.camera_problems(
                self.camera.position)
        if getattr(self.sensor, "occlusions", "none") != "none" and \
                not self.object.closed_contour and self.sensor.extraction != "mask":
            problems.append("sensor occlusions depth tells a cable's hidden samples with "
                            "sensor extraction mask (the segmented blob's sides), not "
                            f"{self.sensor.extraction}")
        if self.driver.kind == "lcm":
            problems += lcm_bus_problems(self.lcm_buses, self.driver.lcm_bus)
            if self.sensor.kind != "rendered":
                problems.append("a real arm's contour comes from camera images: use sensor: "
                                "!Rendered {tracking: ideal | marker} with driver: !Lcm")
        if self.visualization.lcm_bus != NO_LCM:
            problems.append("visualization.lcm_bus: the simulation publishes no LCM (leave "
                            "it out)")
        problems += _plant_problems(self.plant)
        if not (np.isfinite(self.visualization.publish_period) and
                0 < self.visualization.publish_period <= 10):
            problems.append("visualization.publish_period must be in (0, 10] s")
        step = self.plant.time_step
        if not (np.isfinite(step) and MIN_TIME_STEP <= step <= self.servo.period):
            problems.append(f"plant time_step must be in [{MIN_TIME_STEP:g}, the servo period "
                            f"{self.servo.period:g}] s, got {step:g}")
        elif self.servo.period / step > MAX_STEPS_PER_PERIOD:
            problems.append(f"{self.servo.period / step:.0f} plant steps per servo period "
                            f"(time_step {step:g} s) is more than {MAX_STEPS_PER_PERIOD}: a "
                            "run would take hours")
        if self.max_iterations <= self.servo.window_size:
            problems.append("max_iterations must exceed the M initialisation iterations")
        if not self.camera.problems() and not self.object.problems():
            height = self.object.contour_height()
            position, target = np.asarray(self.camera.position), np.asarray(self.camera.target)
            if not position[2] > height:  # the table (z = 0) would hide the object
                problems.append(f"the camera (z = {position[2]:g} m) must be above the "
                                f"object's plane (z = {height:g} m), not under the table")
            elif not target[2] < position[2]:
                problems.append("the camera must look down at the table (camera target "
                                "below its position)")
        return problems

    def _pose_problems(self, spatial: bool) -> list[str]:
        """The initial pose and target offset against the motion dimension; what a
        spatial servo needs (an arm, a rigid plate, a PCA or Fourier method)."""
        given = () if self.object.own_initial_pose else (self.initial_pose,)
        if not spatial:
            problems = [message for values, message in (
                *((values, "initial_pose needs 3 values (x, y, theta)") for values in given),
                (self.target_offset, "target_offset needs 3 values (dx, dy, dtheta)"))
                if len(values) != 3]
            if self.object.spatial_only:
                problems.append(f"object {self.object.kind!r} hangs in space: it needs a "
                                "spatial servo (servo.motion_dimension: 6)")
            return problems
        problems = [message for values, message in (
            *((values, "initial_pose of a spatial servo needs 6 values (x, y, z, roll, "
                       "pitch, yaw)") for values in given),
            (self.target_offset, "target_offset of a spatial servo needs 6 values (dx, dy, "
                                 "dz, droll, dpitch, dyaw)")) if len(values) != 6]
        if self.robot.kind != "arm":
            problems.append(SPATIAL_NEEDS_AN_ARM)
        if self.object.kind not in SPATIAL_OBJECTS:
            problems.append(f"a spatial servo moves a rigid plate, the cable in space or "
                            f"the sponge (object kinds {SPATIAL_OBJECTS}), got "
                            f"{self.object.kind!r}: the planar cable is planar (cable_3d "
                            "hangs in space)")
        return problems

    def _rgbd_problems(self) -> list[str]:
        """What an RGB-D contour needs beyond a PCA method: an object a spatial servo moves."""
        if self.object.kind not in SPATIAL_OBJECTS:
            return [f"an RGB-D contour (servo.contour rgbd) needs a rigid plate, the cable "
                    f"in space or the sponge (object kinds {SPATIAL_OBJECTS}), got "
                    f"{self.object.kind!r}"]
        return []

    @property
    def shown_name(self) -> str:
        """The name for messages (a long one cut short)."""
        name = str(self.name)
        return repr(name if len(name) <= 40 else name[:40] + "...")

    def validate(self) -> None:
        problems = self.problems()
        if problems:
            raise ValueError(f"invalid scenario {self.shown_name}: " + "; ".join(problems))
        initial = self.initial_pose_array()
        if not self.workspace_contains(initial):
            shown = self.servo.pose_space.readable(initial)
            raise ValueError(f"invalid scenario {self.shown_name}: the initial pose "
                             f"{np.round(shown, 4).tolist()} is outside the "
                             "workspace (its box, or the held object's reach)")
        problem = self.table_problem(initial)
        if problem:
            raise ValueError(f"invalid scenario {self.shown_name}: the initial pose {problem}")

    def cost(self) -> dict:
        """What a run of this scenario may cost, at most (``max_iterations``): plant steps,
        the FEM mesh, the cable's segments, the rendered frame, and a rough wall time from
        per-step and per-frame costs measured on a 2-core machine (docs/performance.md)."""
        steps_per_iteration = self.servo.period / self.plant.time_step
        steps = (self.max_iterations + 1) * steps_per_iteration
        vertices = int(np.prod(np.add(self.object.cells, 1))) if self.object.kind == "sponge" \
            else 0
        segments = getattr(self.object, "num_segments", 0)
        width, height, _ = self.camera.intrinsics()
        pixels = width * height if self.sensor.kind == "rendered" else 0
        # Rough costs: a plant step of the rigid box ~0.1 ms, + 0.02 ms per cable segment,
        # + 0.1 ms per FEM vertex; a rendered frame ~70 ns per pixel (VTK, software).
        step_s = 1e-4 + 2e-5 * segments + 1e-4 * vertices
        wall = steps * step_s + (self.max_iterations + 1) * 7e-8 * pixels
        return {"plant_steps_per_iteration": int(round(steps_per_iteration)),
                "plant_steps_at_most": int(round(steps)), "fem_vertices": vertices,
                "cable_segments": segments, "rendered_pixels_per_frame": pixels,
                "rough_wall_time_at_most_s": round(wall, 1)}

    def with_overrides(self, overrides) -> "Scenario":
        """A copy with ``overrides`` (``diagrams.overrides.Override``) laid over it,
        validated."""
        scenario = apply_overrides(self, overrides, Scenario)
        scenario.validate()
        return scenario

    @property
    def object_length(self) -> float:
        """Characteristic length that scales the initial random motions."""
        return self.object.characteristic_length

    def initial_pose_array(self) -> np.ndarray:
        """Initial gripper pose r_0: planar, given for rigid objects, the end of the initial
        arc for a cable; spatial, the given position and roll-pitch-yaw as position and
        unit quaternion (x, y, z, qw, qx, qy, qz)."""
        if self.servo.pose_space.spatial:
            pose = np.asarray(self.object.initial_gripper_pose(self.initial_pose), dtype=float)
            return np.concatenate([pose[:3], rpy_quaternion(pose[3:])])
        return self.object.initial_gripper_pose(self.initial_pose)

    def target_pose(self, target_offset) -> np.ndarray:
        """The initial pose moved by ``target_offset`` (see ``target_offset``)."""
        offset = np.asarray(target_offset, dtype=float)
        initial = self.initial_pose_array()
        if not self.servo.pose_space.spatial:
            return initial + offset
        turned = quaternion_product(rpy_quaternion(offset[3:]), initial[3:])
        return np.concatenate([initial[:3] + offset[:3], normalized_quaternion(turned)])

    def table_clearance(self, pose) -> float:
        """How high (m) the held plate's lowest point is above the table with the gripper
        at spatial pose ``pose`` (inf for a planar pose: held above by construction)."""
        if not self.servo.pose_space.spatial:
            return np.inf
        return self.object.lowest_height(pose_to_transform(pose, 0.0, SPATIAL))

    def table_problem(self, pose) -> str | None:
        """What is wrong with a pose that puts the held object into the table (None:
        nothing)."""
        lowest = self.table_clearance(pose)
        return None if lowest >= 0 else (f"puts {self.object.held_part} {-1e3 * lowest:.0f} "
                                         "mm into the "
                                         "table: lift it or tilt it less")

    def servo_workspace(self) -> PlanarWorkspace | SpatialWorkspace:
        """Where the servo may command the robot: the workspace box and the held object's
        reach (a cable's: ``Cable.reach``); spatial, the box of positions, the tilt and
        the yaw range about the initial orientation."""
        workspace = self.workspace
        if self.servo.pose_space.spatial:
            return SpatialWorkspace.of((workspace.lower, workspace.upper, workspace.max_tilt,
                                        workspace.yaw_lower, workspace.yaw_upper,
                                        *self.object.reach()),
                                       self.initial_pose_array()[3:])
        return PlanarWorkspace.of((workspace.lower, workspace.upper, *self.object.reach()))

    def workspace_contains(self, pose) -> bool:
        return self.servo_workspace().contains(np.asarray(pose, dtype=float))

    def motion_amplitudes(self) -> np.ndarray:
        """The servo's initial motion amplitudes for this object (m, m, rad)."""
        return self.servo.motion_amplitudes(self.object_length)

    def sample_error_bound(self) -> float:
        """The bound on the largest sample error at termination: ``servo.
        max_sample_error_px`` if set, else the sensor's, plus what the scenario's contour
        noise puts on the farthest sample (95 %: ``noise_allowance``)."""
        if self.servo.max_sample_error_px is not None:
            return self.servo.max_sample_error_px
        return self.sensor.max_sample_error_px + noise_allowance(self.servo.num_samples,
                                                                 self.contour_noise_px)


def builtin_scenarios() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


#: Keys of the scenario files before the tagged unions, and what replaced them.
_LEGACY_KEYS = {
    "object_kind": "object: !Box | !LPlate | !Cable {...}",
    "cable": "object: !Cable {...}", "gantry": "robot: !Gantry {...}",
    "arm": "robot: !Arm {...}", "time_step": "plant: {time_step: ...}",
    "end_effector_tracking": "sensor: !Rendered {tracking: ...}",
    "stall_iterations": "servo: {stall_iterations: ...}",
    "stall_tolerance": "servo: {stall_tolerance: ...}",
}
_LEGACY_SERVO_KEYS = ("feature", "estimator", "estimate", "normalized_control")


def _legacy_form(raw: dict) -> str | None:
    """What replaced the first old-form key of a raw scenario mapping, or None."""
    for key, new in _LEGACY_KEYS.items():
        if key in raw:
            return f"'{key}' is now {new}"
    for key, new in (("robot", "!Gantry {} | !Arm {...}"),
                     ("sensor", "!Projected {} | !Rendered {tracking: ...}")):
        if isinstance(raw.get(key), str):
            return f"'{key}: {raw[key]}' is now {key}: {new}"
    if isinstance(raw.get("object"), dict) and "shape" in raw["object"]:
        return "'object: {shape: ...}' is now object: !Box {...} | !LPlate {...}"
    servo = raw.get("servo")
    if isinstance(servo, dict):
        for key in _LEGACY_SERVO_KEYS:
            if key in servo:
                methods = " | ".join(SERVO_METHODS)
                return f"'servo.{key}' is set by the method now (method: {methods})"
    return None


def _resolve(name_or_path: str, relative_to: Path | None = None) -> Path:
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        builtin = SCENARIO_DIR / f"{name_or_path}.yaml"
        if builtin.is_file() or not path.is_file():
            path = builtin
    elif relative_to is not None and not path.is_absolute():
        path = relative_to / path
    if not path.is_file():
        raise FileNotFoundError(
            f"no scenario {name_or_path!r}: built-in scenarios are {builtin_scenarios()}, "
            "or give the path of a YAML file")
    return path


def _load_file(path: Path, chain: tuple[Path, ...] = ()) -> Scenario:
    if path.resolve() in chain:
        raise ValueError(f"scenario {path} is its own base (a cycle of 'base:' entries)")
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:  # refused unread: PyYAML would take minutes over megabytes
        raise ValueError(f"scenario {path} has {size} bytes, more than a scenario holds "
                         f"({MAX_YAML_BYTES})")
    try:
        raw = yaml_load(filename=str(path))
    except Exception as error:  # yaml syntax: PyYAML's errors span several lines
        raise ValueError(f"scenario {path} is not valid YAML: "
                         f"{' '.join(str(error).split())}") from None
    if not isinstance(raw, dict):
        raise ValueError(f"scenario {path} must be a YAML mapping (name: ..., robot: ...)")
    legacy = _legacy_form(raw)
    if legacy is not None:
        raise ValueError(f"scenario {path} uses the old form: {legacy} (see "
                         f"{SCENARIO_DIR / 'box.yaml'})")
    base = raw.get("base") or ""
    defaults = Scenario() if not base else _load_file(_resolve(str(base), path.parent),
                                                       (*chain, path.resolve()))
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=str(path), defaults=defaults)
    except YAML_SHAPE_ERRORS as error:
        # Drake's YAML reader asserts on some shapes (a number where a mapping belongs).
        raise ValueError(f"scenario {path}: {shape_error_text(error)} (is every section a "
                         "mapping, e.g. servo: {gain: 0.1}?)") from None
    scenario.base = str(base)
    if "name" not in raw:
        scenario.name = path.stem
    return scenario


def resolve_scenario(name_or_path: str, overrides=(), robot: str | None = None,
                     sensor: str | None = None, method: str | None = None
                     ) -> tuple[Scenario, list[str]]:
    """``load_scenario``, and what was laid over the file: the ``origin`` of each
    override applied, in order, those a flag or the profile implied included."""
    base = _load_file(_resolve(name_or_path))
    explicit = [*_kind_overrides(base, robot, sensor, method), *overrides]
    scenario = apply_overrides(base, explicit, Scenario)
    if scenario.profile not in PROFILES:
        raise ValueError(f"invalid scenario {scenario.shown_name}: profile must be one of "
                         f"{PROFILES}, got {scenario.profile!r}")
    # The profile lies under every explicit override: laid over the file, then them again.
    profile = profile_overrides(scenario)
    applied = [*profile, *explicit]
    if profile:
        scenario = apply_overrides(base, applied, Scenario)
    scenario.validate()
    return scenario, [override.origin for override in applied]


def load_scenario(name_or_path: str, overrides=(), robot: str | None = None,
                  sensor: str | None = None, method: str | None = None) -> Scenario:
    """A built-in scenario by name (see ``builtin_scenarios()``) or a YAML file path,
    with ``overrides`` (``diagrams.overrides.Override``: ``--set``, ``--scenario-text``)
    laid over it, validated once, here. ``robot`` ("gantry" or "arm"), ``sensor``
    ("projected" or "rendered") and ``method`` are sugar for overrides applied first: a
    robot or sensor of another kind than the scenario's starts from that kind's
    defaults (a sensor's also brings its ``recommended_gain`` when the scenario has the
    paper's alpha)."""
    return resolve_scenario(name_or_path, overrides, robot, sensor, method)[0]


#: Old names of robot kinds, still accepted.
ROBOT_ALIASES = {"lwr": "arm"}


def _kind_overrides(scenario: Scenario, robot: str | None, sensor: str | None,
                    method: str | None) -> list[Override]:
    """The overrides of ``load_scenario``'s robot, sensor and method arguments."""
    overrides = []
    if robot is not None:
        kind = _kind(ROBOTS, ROBOT_ALIASES.get(robot, robot), "robot")
        if scenario.robot.kind != kind.kind:
            overrides.append(Override.set(f"robot=!{kind.__name__} {{}}", f"--robot {robot}"))
    if sensor is not None:
        kind = _kind(SENSORS, sensor, "sensor")
        if scenario.sensor.kind != kind.kind:
            overrides.append(Override.set(f"sensor=!{kind.__name__} {{}}", f"--sensor {sensor}"))
            if scenario.servo.gain == ServoConfig.gain:  # the paper's alpha
                overrides.append(Override.set(
                    f"servo.gain={kind.recommended_gain!r}",
                    f"servo.gain={kind.recommended_gain!r} (implied by --sensor {sensor}: "
                    "that sensor's recommended alpha)"))
    if method is not None:
        overrides.append(Override.set(f"method={method}", f"--method {method}"))
    return overrides


def _kind(kinds: dict, name: str, what: str):
    if name not in kinds:
        raise ValueError(f"{what} must be one of {sorted(kinds)}, got {name!r}")
    return kinds[name]


def scenario_as_dict(scenario: Scenario) -> dict:
    """The scenario as plain data (JSON-able); a tagged kind carries its tag as ``_tag``."""
    return yaml_load(data=yaml_dump_typed(scenario))
