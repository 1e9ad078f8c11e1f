# Covers(?block: block, ?target: target) — the block lies on the table over the whole target region.
def holds(state, objects):
    block, target = objects
    # To cover the target the block's centre must be within half the width difference of the
    # target's (blocks are at most 0.06 wide, targets 0.02), so centres farther apart rule it out.
    if abs(state.get(block, "pose_y_norm") - state.get(target, "pose_y_norm")) > 0.05:
        return False
    # The widths are not features, and a block in the hand keeps its old position on the line:
    # whether it really lies over the whole target the image tells.
    attention_image = state.crop_to_objects([block, target])
    return state.evaluate_simple_assertion(f"{block.id_name} covers {target.id_name}", attention_image)
