# Holding(?block: block) — the robot's hand is holding the block.
def holds(state, objects):
    block, = objects
    robot = state.get_objects(_robot_type)[0]
    # An open hand holds nothing.
    if state.get(robot, "fingers") > 0.5:
        return False
    # The hand grasps a block from above, somewhere along its width (at most 0.06), so a block
    # far from the hand along the line is not the one it holds.
    if abs(state.get(robot, "pose_y_norm") - state.get(block, "pose_y_norm")) > 0.05:
        return False
    # Which block hangs between the closed fingers only the image shows.
    attention_image = state.crop_to_objects([robot, block])
    return state.evaluate_simple_assertion(f"{robot.id_name} is holding {block.id_name}", attention_image)
