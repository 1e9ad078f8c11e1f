# MachineOn(?machine: machine) — the machine has been turned on by its button.
def holds(state, objects):
    machine, = objects
    # The machine's on/off state is a readable feature here.
    return state.get(machine, "is_on") > 0.5
