"""The arm's joint command source: a LeafSystem whose state lives in the Drake Context.

Its output is the desired state [q; v] of the arm and finger actuators (actuator order), which
the plant's PD actuators track. What it commands is state of the Context (so that a station's
`reset` restores it with everything else, scene/station.py):

- abstract state `command`: a `Command` - the trajectory the controllers (scene/motion.py)
  gave it between simulation segments, or None, and the `hold` value it keeps before the first
  trajectory and after the last one ends (a trajectory's end value);
- discrete state `placed`: how many objects the robot has released over the dishwasher (the
  robot's memory of where it put things: the next release spot);
- numeric parameter `offset`: the joints' constant tracking offset (a randomised world's,
  scene/variation.py), added to every command.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Command:
    """One command: a trajectory (a PiecewisePolynomial over the actuators; None: hold) and the
    value held outside it. Never changed in place: a new command replaces it."""

    traj: object
    hold: np.ndarray


def make_command_source(n: int, q0: np.ndarray):
    """A JointCommandSource for `n` actuators holding `q0` in its default context."""
    from pydrake.common.value import AbstractValue
    from pydrake.systems.framework import BasicVector, LeafSystem

    class JointCommandSource(LeafSystem):
        def __init__(self):
            super().__init__()
            self.n = n
            self._command = self.DeclareAbstractState(AbstractValue.Make(Command(None, np.asarray(q0, float).copy())))
            self._placed = self.DeclareDiscreteState(1)
            self._offset = self.DeclareNumericParameter(BasicVector(np.zeros(n)))
            self.DeclareVectorOutputPort("desired_state", BasicVector(2 * n), self._calc,
                                         prerequisites_of_calc={self.time_ticket(), self.all_state_ticket(),
                                                                self.all_parameters_ticket()})

        # ---- the Context's values (each takes this system's own context)
        def command(self, context) -> Command:
            return context.get_abstract_state(self._command).get_value()

        def set_trajectory(self, context, traj) -> None:
            """Track `traj`; afterwards hold its end value."""
            context.get_mutable_abstract_state(self._command).set_value(
                Command(traj, traj.value(traj.end_time()).ravel().copy()))

        def set_hold(self, context, q: np.ndarray) -> None:
            context.get_mutable_abstract_state(self._command).set_value(Command(None, np.asarray(q, float).copy()))

        def placed(self, context) -> int:
            return int(context.get_discrete_state(self._placed).get_value()[0])

        def set_placed(self, context, count: int) -> None:
            context.get_mutable_discrete_state(self._placed).set_value([float(count)])

        def offset(self, context) -> np.ndarray:
            return np.array(context.get_numeric_parameter(self._offset).get_value())

        def set_offset(self, context, offset: np.ndarray) -> None:
            context.get_mutable_numeric_parameter(self._offset).set_value(np.asarray(offset, float))

        def _calc(self, context, output):
            c = self.command(context)
            offset = context.get_numeric_parameter(self._offset).get_value()
            t = context.get_time()
            tr = c.traj
            if tr is None or t >= tr.end_time():
                output.SetFromVector(np.concatenate([c.hold + offset, np.zeros(self.n)]))
            else:
                t = max(t, tr.start_time())
                output.SetFromVector(np.concatenate([tr.value(t).ravel() + offset,
                                                     tr.EvalDerivative(t, 1).ravel()]))

    return JointCommandSource()
