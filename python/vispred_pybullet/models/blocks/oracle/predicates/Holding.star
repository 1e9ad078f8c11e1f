# Holding(?block: block) — the robot's gripper is holding the block.
def holds(state, objects):
    block, = objects
    robot = state.get_objects(_robot_type)[0]
    # An open gripper holds nothing.
    if state.get(robot, "fingers") > 0.5:
        return False
    # A held block hangs between the fingers, so one away from the hand is not held. Blocks are
    # 0.045 m cubes; anything more than one block away from the hand is clearly elsewhere.
    for feature in ["pose_x", "pose_y", "pose_z"]:
        if abs(state.get(robot, feature) - state.get(block, feature)) > 0.045:
            return False
    # Whether the closed fingers really hold it only the image shows.
    attention_image = state.crop_to_objects([robot, block])
    return state.evaluate_simple_assertion(f"{robot.id_name} is holding {block.id_name}", attention_image)
