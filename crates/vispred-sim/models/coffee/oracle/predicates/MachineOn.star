# MachineOn(?machine: coffee_machine) — the coffee machine is turned on.
def holds(state, objects):
    machine, = objects
    # The machine's state shows only in the image (its button and light turn green when on).
    attention_image = state.crop_to_objects([machine])
    return state.evaluate_simple_assertion(f"{machine.id_name} is turned on", attention_image)
