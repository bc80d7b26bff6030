"""Drivers: what moves the robot, the scenario kinds ``driver: !Simulated {}`` (the
robot is a MultibodyPlant model, simulated with the object) and ``driver: !Lcm {...}``
(a real KUKA arm through Drake's LCM iiwa interface; see ``diagrams.hardware``)."""

from dataclasses import dataclass
from typing import ClassVar


@dataclass
class Simulated:
    """The robot and the object are simulated in one MultibodyPlant."""

    kind: ClassVar[str] = "simulated"

    def problems(self, robot) -> list[str]:
        del robot
        return []


@dataclass
class Lcm:
    """A real arm over LCM: joint position commands on ``command_channel``
    (``lcmt_iiwa_command``, from the same differential IK as in simulation) and the
    measured joints on ``status_channel`` (``lcmt_iiwa_status``), as Drake's
    ``manipulation/kuka_iiwa`` driver speaks them; camera images on
    ``image_channel`` (``lcmt_image_array``, e.g. from Drake's ``ImageToLcmImageArrayT``
    or any camera process that publishes them)."""

    kind: ClassVar[str] = "lcm"
    lcm_url: str = "udpm://239.255.76.67:7667?ttl=0"  # Drake's default LCM URL
    command_channel: str = "IIWA_COMMAND"
    status_channel: str = "IIWA_STATUS"
    image_channel: str = "DRAKE_RGBD_CAMERA_IMAGES"
    command_period: float = 0.005  # s between command messages (the driver's 200 Hz)

    def problems(self, robot) -> list[str]:
        problems = []
        if getattr(robot, "kind", None) != "lwr":
            problems.append("driver !Lcm commands a KUKA arm: it needs robot: !Arm {...}")
        if not all((self.lcm_url, self.command_channel, self.status_channel,
                    self.image_channel)):
            problems.append("driver !Lcm needs lcm_url and the three channel names")
        if not self.command_period > 0:
            problems.append("driver command_period must be > 0 s")
        return problems
