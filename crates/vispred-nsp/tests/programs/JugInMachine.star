# JugInMachine(?jug: jug, ?machine: coffee_machine) — jug ?x is placed inside coffee machine ?y.
from typing import Sequence


def _JugInMachine_NSP_holds(state: RawState, objects: Sequence[Object]) -> bool:
    """Jug ?x is placed inside coffee machine ?y."""
    jug, machine = objects
    # If the jug is being held, it cannot be in the machine.
    if _RobotHolding_NSP_holds(state, [state.get_objects(_robot_type)[0], jug]):
        return False

    # Crop the image to focus on the jug and the coffee machine.
    attention_image = state.crop_to_objects([jug, machine])
    jug_name = jug.id_name
    machine_name = machine.id_name
    return state.evaluate_simple_assertion(
        f"{jug_name} is placed inside {machine_name}.", attention_image
    )
