# HandEmpty() — the robot's hand holds no block.
def holds(state, objects):
    # There is one robot. Its fingers close only around a block it picks and open again when it
    # puts the block down, so open fingers mean an empty hand and closed ones a held block.
    robot = state.get_objects(_robot_type)[0]
    return state.get(robot, "fingers") > 0.5
