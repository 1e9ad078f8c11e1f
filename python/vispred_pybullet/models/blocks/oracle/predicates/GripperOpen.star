# GripperOpen(?robot: robot) — the robot's gripper is open.
def holds(state, objects):
    robot, = objects
    # The fingers feature is 1 when open and 0 when closed.
    return state.get(robot, "fingers") > 0.5
