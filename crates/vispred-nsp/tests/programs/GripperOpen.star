# GripperOpen(?robot: robot) — the robot's gripper is open.
from typing import Sequence


def _GripperOpen_NSP_holds(state: RawState, objects: Sequence[Object]) -> bool:
    robot, = objects
    return state.get(robot, "fingers") > 0.5
