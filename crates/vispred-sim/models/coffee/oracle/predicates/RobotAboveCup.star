# RobotAboveCup(?robot: robot, ?cup: cup) — the robot holds a jug in the pouring region of the cup.
def holds(state, objects):
    robot, cup = objects
    for jug in state.get_objects(_jug_type):
        if _Holding_NSP_holds(state, [robot, jug]) and _JugAboveCup_NSP_holds(state, [jug, cup]):
            return True
    return False
