from typing import Sequence


def _Gripping_NSP_holds(state: RawState, objects: Sequence[Object]) -> bool:
    """Gripping(?robot: robot, ?block: block) — the robot is gripping the block.

    Determine if the robot in objects is gripping the block in objects
    in the scene image."""
    robot, block = objects
    robot_name = robot.id_name
    block_name = block.id_name

    # If the robot's fingers are open, it can't be gripping anything.
    if state.get(robot, "fingers") > 0:
        return False

    # Crop the scene image to the smallest bounding box that include both objects.
    attention_image = state.crop_to_objects([robot, block])
    return state.evaluate_simple_assertion(
        f"{robot_name} is gripping {block_name}.", attention_image)
