# ClearPlate(?plate: plate) — no block rests directly on the plate.
def holds(state, objects):
    plate, = objects
    for block in state.get_objects(_block_type):
        if _DirectlyOnPlate_NSP_holds(state, [block, plate]):
            return False
    return True
