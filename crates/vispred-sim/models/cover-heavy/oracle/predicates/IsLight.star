# IsLight(?block: block) — the block is light enough for the robot to lift.
def holds(state, objects):
    block, = objects
    # Weight is not a feature; it shows as colour: light blocks are green, heavy ones red.
    attention_image = state.crop_to_objects([block])
    return state.evaluate_simple_assertion(f"{block.id_name} is green", attention_image)
