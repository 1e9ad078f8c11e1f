# HandEmpty(?robot: robot) — the robot's hand is free: neither holding nor twisting a jug.
def holds(state, objects):
    robot, = objects
    for jug in state.get_objects(_jug_type):
        if _Holding_NSP_holds(state, [robot, jug]) or _Twisting_NSP_holds(state, [robot, jug]):
            return False
    return True
