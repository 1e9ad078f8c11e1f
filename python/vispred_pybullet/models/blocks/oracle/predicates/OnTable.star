# OnTable(?block: block) — the block rests directly on the table's surface.
def holds(state, objects):
    block, = objects
    x, y, z = state.get(block, "pose_x"), state.get(block, "pose_y"), state.get(block, "pose_z")
    # A block higher than another block at its spot is on that pile (or lifted above it), not
    # on the table.
    for other in state.get_objects(_block_type):
        if other == block:
            continue
        same_spot = abs(x - state.get(other, "pose_x")) <= 0.02 and abs(y - state.get(other, "pose_y")) <= 0.02
        if same_spot and state.get(other, "pose_z") < z:
            return False
    # A block lifted off the table has nothing under it either: the image tells whether it
    # still rests on the table.
    table = state.get_objects(_table_type)[0]
    attention_image = state.crop_to_objects([block, table])
    return state.evaluate_simple_assertion(
        f"{block.id_name} is directly on top of {table.id_name}", attention_image
    )
