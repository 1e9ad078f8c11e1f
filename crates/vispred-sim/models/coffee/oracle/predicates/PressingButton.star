# PressingButton(?robot: robot, ?machine: coffee_machine) — the robot's hand is on the machine's button.
def holds(state, objects):
    robot, machine = objects
    # The machine never moves and has no position features; its button faces the robot at
    # (0.98, 1.3625, 0.46). The hand presses it when within sqrt(0.001) of it.
    dx = state.get(robot, "x") - 0.98
    dy = state.get(robot, "y") - 1.3625
    dz = state.get(robot, "z") - 0.46
    return dx * dx + dy * dy + dz * dz < 0.001
