# Holding(?block: block) — the robot's gripper is holding the block.
def holds(state, objects):
    block, = objects
    # Here the held flag is one of the features the learner may read.
    return state.get(block, "held") > 0.5
