# Clear(?block: block) — the block is on a pile or plate with no block on top of it (a held block is not clear).
def holds(state, objects):
    block, = objects
    if state.get(block, "held") > 0.5:
        return False
    for other in state.get_objects(_block_type):
        if _DirectlyOn_NSP_holds(state, [other, block]):
            return False
    return True
