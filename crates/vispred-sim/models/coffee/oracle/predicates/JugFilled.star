# JugFilled(?jug: jug) — the jug is filled with coffee.
def holds(state, objects):
    jug, = objects
    # The coffee in the glass jug is not a feature; only the image shows it.
    attention_image = state.crop_to_objects([jug])
    return state.evaluate_simple_assertion(f"{jug.id_name} is filled with coffee", attention_image)
