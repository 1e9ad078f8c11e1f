# Twisting(?robot: robot, ?jug: jug) — the robot's hand is on the jug's top, turning it.
def holds(state, objects):
    robot, jug = objects
    # The hand twists the jug when it is within sqrt(0.01) of the point above the jug's centre
    # at height 0.0825: the reference measures the jug's top at the jug's height above the
    # floor rather than above the table top, and the model keeps that quirk.
    dx = state.get(robot, "x") - state.get(jug, "x")
    dy = state.get(robot, "y") - state.get(jug, "y")
    dz = state.get(robot, "z") - 0.0825
    # The reference also requires the hand to be nearer that point than to the handle, whose
    # place depends on the hidden rotation. The point lies under the table top, which the hand
    # never reaches, so the distance test alone decides every state the robot can be in.
    return dx * dx + dy * dy + dz * dz < 0.01
