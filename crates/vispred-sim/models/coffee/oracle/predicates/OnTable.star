# OnTable(?jug: jug) — the jug stands on the table, neither held nor in the machine.
def holds(state, objects):
    jug, = objects
    # The jug is either in the robot's hand, in the machine, or on the table.
    if _Holding_NSP_holds(state, [state.get_objects(_robot_type)[0], jug]):
        return False
    for machine in state.get_objects(_coffee_machine_type):
        if _JugInMachine_NSP_holds(state, [jug, machine]):
            return False
    return True
