# DirectlyOn(?block: block, ?other: block) — the block rests directly on the other block, with no block in between.
def holds(state, objects):
    block, other = objects
    if block == other:
        return False
    # A block in the gripper rests on nothing, and nothing rests on it.
    if state.get(block, "held") > 0.5 or state.get(other, "held") > 0.5:
        return False
    x, y, z = state.get(block, "pose_x"), state.get(block, "pose_y"), state.get(block, "pose_z")
    # Stacked blocks share their x and y (piles stand more than a block apart) and the upper one
    # is higher.
    if abs(x - state.get(other, "pose_x")) > 0.02 or abs(y - state.get(other, "pose_y")) > 0.02:
        return False
    other_z = state.get(other, "pose_z")
    if z <= other_z:
        return False
    # Blocks that are not held rest on something, so a pile has no gaps: the block is directly
    # on the other unless a third block of the pile lies between them.
    for middle in state.get_objects(_block_type):
        if middle == block or middle == other or state.get(middle, "held") > 0.5:
            continue
        same_spot = abs(x - state.get(middle, "pose_x")) <= 0.02 and abs(y - state.get(middle, "pose_y")) <= 0.02
        if same_spot and other_z < state.get(middle, "pose_z") < z:
            return False
    return True
