# NotAboveCup(?robot: robot, ?jug: jug) — the robot's jug is not in the pouring region of any cup.
def holds(state, objects):
    robot, jug = objects
    # JugAboveCup asks whether the (only) robot holds the jug, so the robot needs no test here.
    return not any([_JugAboveCup_NSP_holds(state, [jug, cup]) for cup in state.get_objects(_cup_type)])
