# NotSameCup(?cup: cup, ?other: cup) — the two cups are different cups.
def holds(state, objects):
    cup, other = objects
    return cup != other
