"""KUKA 7-DoF arm models authored from published kinematic parameters.

We ship our own SDFormat models so that nothing is fetched at run time (the
official ``package://drake_models`` meshes need the internet). The kinematic
chain follows KUKA's documented geometry: seven revolute joints whose axes
alternate between the link axis (z) and a perpendicular axis (y), link offsets
along z in the zero (stretched, upright) configuration, the documented joint
position, velocity and torque limits. Geometry is simple cylinders (visual and
collision); inertias are those of solid cylinders of the documented link
masses (plausible, not identified).

Run ``python -m diagrams.arm_models`` to regenerate ``models/*.sdf`` (``--check``: say
whether the committed files match, write nothing); a test checks they match.

Sources of the numbers: KUKA LWR 4+ specification (link lengths 0.31 / 0.4 /
0.39 / 0.078 m from base to flange, limits +-170/120 deg, max speeds
110-204 deg/s, torques 176/100/30 N m); KUKA LBR iiwa 14 R820 data sheet
(0.36 / 0.42 / 0.4 / 0.126 m, limits +-170/120/175 deg, 85-135 deg/s,
320/176/110/40 N m).
"""

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

# Beside this package: the repository's models/ in a clone, contour_servo/models in a wheel.
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"


@dataclass(frozen=True)
class ArmSpec:
    name: str
    # Offset along z of joint j's origin from the previous joint's (joint 1 from the base).
    joint_offsets: tuple[float, ...]
    flange_offset: float  # from joint 7 to the flange, along z
    axes: tuple[tuple[float, float, float], ...]
    position_limits_deg: tuple[float, ...]
    velocity_limits_deg: tuple[float, ...]
    effort_limits: tuple[float, ...]
    link_masses: tuple[float, ...]  # base, links 1..7
    link_radius: float
    # Visual colours (SDFormat rgba), alternating from the base. Saturated on purpose: a
    # dark cable is segmented as dark *and* colourless, so shaded arm parts stay out of it.
    link_colors: tuple[str, str]


_AXES = ((0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1))

LWR4 = ArmSpec(
    name="kuka_lwr4",
    # 0.11 base + 0.2 = 0.31 m to the shoulder; 0.2 + 0.2 = 0.4 upper arm; 0.2 + 0.19 = 0.39 forearm
    joint_offsets=(0.11, 0.20, 0.20, 0.20, 0.20, 0.19, 0.0),
    flange_offset=0.078,
    axes=_AXES,
    position_limits_deg=(170, 120, 170, 120, 170, 120, 170),
    velocity_limits_deg=(110, 110, 128, 128, 204, 184, 184),
    effort_limits=(176, 176, 100, 100, 100, 30, 30),
    link_masses=(2.0, 2.7, 2.7, 2.7, 2.7, 1.7, 1.6, 0.3),
    link_radius=0.06,
    link_colors=("0.9 0.45 0.05 1", "0.9 0.45 0.05 1"),  # the LWR 4+ is KUKA orange all over
)

IIWA14 = ArmSpec(
    name="kuka_iiwa14",
    # 0.1575 + 0.2025 = 0.36; 0.2045 + 0.2155 = 0.42; 0.1845 + 0.2155 = 0.40; 0.081 + 0.045
    joint_offsets=(0.1575, 0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081),
    flange_offset=0.045,
    axes=_AXES,
    position_limits_deg=(170, 120, 170, 120, 170, 120, 175),
    velocity_limits_deg=(85, 85, 100, 75, 130, 135, 135),
    effort_limits=(320, 320, 176, 176, 110, 40, 40),
    link_masses=(5.0, 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 0.3),
    link_radius=0.065,
    link_colors=("0.9 0.45 0.05 1", "0.85 0.85 0.85 1"),  # orange and light grey
)

ARMS = {"lwr4": LWR4, "iiwa14": IIWA14}


def _cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    ixx = mass * (3 * radius**2 + length**2) / 12.0
    return ixx, ixx, 0.5 * mass * radius**2


def _link_xml(index: int, spec: ArmSpec, length: float) -> str:
    """Link ``index`` (0 = base) spans [0, length] along its own z axis."""
    mass = spec.link_masses[index]
    radius = spec.link_radius * (1.0 if index < 5 else 0.8)
    length = max(length, 0.04)
    ixx, iyy, izz = _cylinder_inertia(mass, radius, length)
    color = spec.link_colors[index % 2]
    geometry = (f"<geometry><cylinder><radius>{radius:.4f}</radius>"
                f"<length>{length:.4f}</length></cylinder></geometry>")
    pose = f"<pose>0 0 {0.5 * length:.4f} 0 0 0</pose>"
    placement = "" if index == 0 else (
        f'\n      <pose relative_to="joint_a{index}">0 0 0 0 0 0</pose>')
    return f"""    <link name="link_{index}">{placement}
      <inertial>
        {pose}
        <mass>{mass}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="link_{index}_visual">
        {pose}
        {geometry}
        <material><diffuse>{color}</diffuse></material>
      </visual>
      <collision name="link_{index}_collision">
        {pose}
        {geometry}
      </collision>
    </link>
"""


def arm_sdf(spec: ArmSpec) -> str:
    """The SDFormat text of one arm: links link_0..link_7, joints joint_a1..joint_a7,
    and a frame ``flange`` on link_7 (tool flange, z out of the flange)."""
    offsets = list(spec.joint_offsets) + [spec.flange_offset]
    links = [_link_xml(i, spec, offsets[i]) for i in range(8)]
    joints = []
    for j in range(7):
        lower, upper = np.radians(-spec.position_limits_deg[j]), np.radians(
            spec.position_limits_deg[j])
        axis = " ".join(str(a) for a in spec.axes[j])
        joints.append(f"""    <joint name="joint_a{j + 1}" type="revolute">
      <parent>link_{j}</parent>
      <child>link_{j + 1}</child>
      <pose relative_to="link_{j}">0 0 {spec.joint_offsets[j]} 0 0 0</pose>
      <axis>
        <xyz>{axis}</xyz>
        <limit>
          <lower>{lower:.6f}</lower>
          <upper>{upper:.6f}</upper>
          <effort>{spec.effort_limits[j]}</effort>
          <velocity>{np.radians(spec.velocity_limits_deg[j]):.6f}</velocity>
        </limit>
        <dynamics><damping>0.5</damping></dynamics>
      </axis>
    </joint>
""")
    members = "".join(f"\n      <drake:member>link_{i}</drake:member>" for i in range(8))
    return f"""<?xml version="1.0"?>
<!-- {escape(spec.name)}: generated by `python -m diagrams.arm_models` from published
     kinematic parameters (see diagrams/arm_models.py). Do not edit by hand. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{spec.name}">
{"".join(links)}{"".join(joints)}    <!-- Cylinders overlap at the joints: no self-collision -->
    <drake:collision_filter_group name="arm_links">{members}
      <drake:ignored_collision_filter_group>arm_links</drake:ignored_collision_filter_group>
    </drake:collision_filter_group>
    <frame name="flange" attached_to="link_7">
      <pose relative_to="link_7">0 0 {spec.flange_offset} 0 0 0</pose>
    </frame>
  </model>
</sdf>
"""


def model_path(arm: str) -> Path:
    if arm not in ARMS:
        raise ValueError(f"unknown arm model {arm!r}; choose from {sorted(ARMS)}")
    return MODELS_DIR / f"{ARMS[arm].name}.sdf"


def stale_models() -> list[Path]:
    """The model files that differ from what ``arm_sdf`` generates (or are missing)."""
    return [model_path(arm) for arm, spec in ARMS.items()
            if not model_path(arm).is_file() or model_path(arm).read_text() != arm_sdf(spec)]


def main(argv=None) -> int:
    from diagrams.cli import OneLineErrorParser

    parser = OneLineErrorParser(prog="python -m diagrams.arm_models",
                                description="Regenerate the arm models models/*.sdf from "
                                            "their published kinematic parameters.")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 and name the files that differ from what "
                             "would be generated")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_models()
        for path in stale:
            print(f"stale: {path} (run python -m diagrams.arm_models)")
        if not stale:
            print(f"up to date: {', '.join(str(model_path(arm)) for arm in ARMS)}")
        return 1 if stale else 0
    MODELS_DIR.mkdir(exist_ok=True)
    for arm, spec in ARMS.items():
        model_path(arm).write_text(arm_sdf(spec))
        print(f"wrote {model_path(arm)}")
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
