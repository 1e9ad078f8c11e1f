# EmptyGripper(?robot: robot) — the robot's gripper is empty.
def _EmptyGripper_NSP_holds(state: RawState, objects: Sequence[Object]) -> bool:
    """Determine if the gripper of robot in objects is empty in the scene image."""
    robot, = objects
    # If the robot's fingers are closed, it can't be empty.
    if state.get(robot, "fingers") < 1:
        return False
    return True
