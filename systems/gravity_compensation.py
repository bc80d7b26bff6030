"""Gravity compensation feed-forward for position-controlled joints.

The plant's PD actuators add this feed-forward to their PD torque; without it a
7-DoF arm sags under its own weight by a few centidegrees at the PD gains used
here, which biases every planar motion the servo commands.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem, ValueProducer


class GravityCompensation(LeafSystem):
    """Actuation u = -tau_g(q) computed on a controller model of the robot.

    .. pydrake_system::

        name: GravityCompensation
        input_ports:
        - robot_state
        output_ports:
        - actuation

    ``controller_plant`` is a finalized model of the robot alone (what the
    controller knows); ``robot_state`` is [q; v] of that model's positions and
    velocities. All joints must be actuated, one actuator per joint, in order.
    """

    def __init__(self, controller_plant: MultibodyPlant):
        super().__init__()
        if controller_plant.num_actuators() != controller_plant.num_velocities():
            raise ValueError("gravity compensation needs one actuator per joint")
        self._plant = controller_plant
        self._B_inv = np.linalg.inv(controller_plant.MakeActuationMatrix())
        nq, nv = controller_plant.num_positions(), controller_plant.num_velocities()
        self._nq = nq
        self._state_port = self.DeclareVectorInputPort("robot_state", nq + nv)
        # Scratch controller-plant context, one per Context (so clones stay independent).
        self._scratch = self.DeclareCacheEntry(
            "controller plant context",
            ValueProducer(allocate=lambda: AbstractValue.Make(
                controller_plant.CreateDefaultContext()), calc=lambda context, value: None),
            {self.nothing_ticket()})
        self.DeclareVectorOutputPort("actuation", controller_plant.num_actuators(),
                                     self._calc, {self._state_port.ticket()})

    def _calc(self, context, output):
        scratch = self._scratch.get_mutable_cache_entry_value(context)
        plant_context = scratch.GetMutableValueOrThrow()
        self._plant.SetPositions(plant_context, self._state_port.Eval(context)[: self._nq])
        tau_g = self._plant.CalcGravityGeneralizedForces(plant_context)
        output.SetFromVector(-self._B_inv @ tau_g)
