# IsBlock(?block: block) — the object is one of the blocks (the movable pieces that cover targets).
def holds(state, objects):
    block, = objects
    # Which objects are blocks is what their type says; no feature or image is needed.
    return block.type == _block_type
