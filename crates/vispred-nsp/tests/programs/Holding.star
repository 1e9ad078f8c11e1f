# Holding(?robot: robot, ?block: block) — the robot's gripper is holding the block.
from typing import Sequence


def _Holding_NSP_holds(state: RawState, objects: Sequence[Object]) -> bool:
    robot, block = objects
    # If the gripper is open, the robot cannot be holding anything
    if state.get(robot, "fingers") > 0.5:
        return False

    # Crop the image to focus on the robot and block
    attention_image = state.crop_to_objects([robot, block])
    robot_name = robot.id_name
    block_name = block.id_name
    return state.evaluate_simple_assertion(
        f"{robot_name} is holding {block_name}", attention_image
    )
