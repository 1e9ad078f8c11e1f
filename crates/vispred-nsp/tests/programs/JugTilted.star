# JugTilted(?jug: jug) — the jug is rotated by a non-zero angle.
def _JugTilted_NSP_holds(state: RawState, objects: Sequence[Object]) -> bool:
    """Determine if the jug is rotated by a non-zero angle."""
    jug, = objects
    # Assuming a rotation value of 0 means upright, any other value implies rotation
    return abs(state.get(jug, "rot")) > 0.1
