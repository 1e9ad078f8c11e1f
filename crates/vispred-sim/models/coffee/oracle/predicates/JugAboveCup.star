# JugAboveCup(?jug: jug, ?cup: cup) — the jug is held in the pouring region of the cup.
def holds(state, objects):
    jug, cup = objects
    robot = state.get_objects(_robot_type)[0]
    # Only a jug in the hand is carried over a cup.
    if not _Holding_NSP_holds(state, [robot, jug]):
        return False
    # The jug's base is at the jug's x and y and the hand's height less the handle's (3/4 of the
    # jug's 0.0825); it pours from (cup x + 0.0135, cup y - 0.108, 0.40625). The region is the
    # reference's, within distance 1 of that point.
    dx = state.get(jug, "x") - (state.get(cup, "x") + 0.0135)
    dy = state.get(jug, "y") - (state.get(cup, "y") - 0.108)
    dz = state.get(robot, "z") - 0.75 * 0.0825 - 0.40625
    return dx * dx + dy * dy + dz * dz < 1.0
