# DirectlyOnPlate(?block: block, ?plate: plate) — the block rests directly on the plate, at the bottom of its pile.
def holds(state, objects):
    block, plate = objects
    # A block in the gripper rests on nothing.
    if state.get(block, "held") > 0.5:
        return False
    # A block above another block of its pile rests on that block, not on the plate.
    x, y, z = state.get(block, "pose_x"), state.get(block, "pose_y"), state.get(block, "pose_z")
    for other in state.get_objects(_block_type):
        if other == block or state.get(other, "held") > 0.5:
            continue
        same_spot = abs(x - state.get(other, "pose_x")) <= 0.02 and abs(y - state.get(other, "pose_y")) <= 0.02
        if same_spot and state.get(other, "pose_z") < z:
            return False
    # Plates have no position features: which plate the bottom block stands on the image shows.
    attention_image = state.crop_to_objects([block, plate])
    return state.evaluate_simple_assertion(
        f"{block.id_name} is directly on top of {plate.id_name}", attention_image
    )
