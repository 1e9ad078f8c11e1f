# RobotHolding(?robot: robot, ?jug: jug) — the robot is holding the jug.
from typing import Sequence


def _RobotHolding_NSP_holds(state: RawState, objects: Sequence[Object]) -> bool:
    robot, jug = objects
    if state.get(robot, "fingers") > 0.5:
        return False
    attention_image = state.crop_to_objects([robot, jug])
    return state.evaluate_simple_assertion(f"{robot.id_name} is holding {jug.id_name}", attention_image)
