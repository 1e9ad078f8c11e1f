# CupFilled(?cup: cup) — the cup has been filled with coffee.
def holds(state, objects):
    cup, = objects
    # The liquid in a cup is not a feature; only the image shows it.
    attention_image = state.crop_to_objects([cup])
    return state.evaluate_simple_assertion(f"{cup.id_name} has coffee in it", attention_image)
