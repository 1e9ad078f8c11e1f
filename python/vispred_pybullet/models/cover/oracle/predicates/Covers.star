# Covers(?block: block, ?target: target) — the block lies on the table over the whole target region.
def holds(state, objects):
    block, target = objects
    # To cover the target the block's centre must be within half the width difference of the
    # target's (blocks are at most 0.06 wide, targets 0.02), so centres farther apart rule it out.
    gap = abs(state.get(block, "pose_y_norm") - state.get(target, "pose_y_norm"))
    if gap > 0.05:
        return False
    # A block in the hand keeps its old position on the line: it covers nothing.
    robot = state.get_objects(_robot_type)[0]
    if state.get(robot, "fingers") < 0.5:
        hand = state.crop_to_objects([robot, block])
        if state.evaluate_simple_assertion(f"{robot.id_name} is holding {block.id_name}", hand):
            return False
    # A covered target is hidden under its block: nothing of it is in the image but perhaps
    # a sliver of its front edge (its box is empty or a few pixels high); then the block
    # nearest to it is the one on top.
    if state.get(target, "bbox_upper") - state.get(target, "bbox_lower") < 3:
        for other in state.get_objects(_block_type):
            if other != block and abs(state.get(other, "pose_y_norm") - state.get(target, "pose_y_norm")) < gap:
                return False
        return True
    # Part of the target shows: whether the block lies over all of it, the image tells.
    attention_image = state.crop_to_objects([block, target])
    return state.evaluate_simple_assertion(f"{block.id_name} covers {target.id_name}", attention_image)
