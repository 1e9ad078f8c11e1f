# Holding(?robot: robot, ?jug: jug) — the robot is holding the jug by its handle.
def holds(state, objects):
    robot, jug = objects
    # Open fingers (0.4) hold nothing; closed ones are at 0.1.
    if state.get(robot, "fingers") > 0.25:
        return False
    # Whether the closed hand has the jug's handle only the image shows.
    attention_image = state.crop_to_objects([robot, jug])
    return state.evaluate_simple_assertion(f"{robot.id_name} is holding {jug.id_name}", attention_image)
