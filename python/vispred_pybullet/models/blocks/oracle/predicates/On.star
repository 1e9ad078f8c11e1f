# On(?block: block, ?other: block) — the block rests directly on the other block, with no block in between.
def holds(state, objects):
    block, other = objects
    if block == other:
        return False
    x, y, z = state.get(block, "pose_x"), state.get(block, "pose_y"), state.get(block, "pose_z")
    # Stacked blocks share their x and y (piles stand more than a block apart) and the upper one
    # is higher; blocks are 0.045 m cubes.
    if abs(x - state.get(other, "pose_x")) > 0.02 or abs(y - state.get(other, "pose_y")) > 0.02:
        return False
    other_z = state.get(other, "pose_z")
    if z <= other_z:
        return False
    # A third block of the same pile between the two means it is not directly on the other.
    for middle in state.get_objects(_block_type):
        if middle == block or middle == other:
            continue
        same_spot = abs(x - state.get(middle, "pose_x")) <= 0.02 and abs(y - state.get(middle, "pose_y")) <= 0.02
        if same_spot and other_z < state.get(middle, "pose_z") < z:
            return False
    # A block lifted in the gripper also stands above its old pile, and holding is not a
    # feature: whether it rests on the other block the image tells.
    attention_image = state.crop_to_objects([block, other])
    return state.evaluate_simple_assertion(
        f"{block.id_name} is directly on top of {other.id_name}", attention_image
    )
