# JugPickable(?jug: jug) — the jug's handle faces the robot, so the robot can pick it up.
def holds(state, objects):
    jug, = objects
    # The hand closes only on a handle that faces it, so a jug in the hand was pickable and
    # still is; a jug tipped in the hand for pouring would also look rotated in the image.
    if _Holding_NSP_holds(state, [state.get_objects(_robot_type)[0], jug]):
        return True
    # The jug's rotation is not a feature: a jug turned away from the robot looks rotated.
    attention_image = state.crop_to_objects([jug])
    return not state.evaluate_simple_assertion(f"{jug.id_name} is rotated", attention_image)
