# JugInMachine(?jug: jug, ?machine: coffee_machine) — the jug stands in the coffee machine, under its spout.
def holds(state, objects):
    jug, machine = objects
    # A jug in the robot's hand is not standing in the machine.
    if _Holding_NSP_holds(state, [state.get_objects(_robot_type)[0], jug]):
        return False
    # The machine has no position features: the image shows whether the jug is in it.
    attention_image = state.crop_to_objects([jug, machine])
    return state.evaluate_simple_assertion(f"{jug.id_name} is inside {machine.id_name}", attention_image)
