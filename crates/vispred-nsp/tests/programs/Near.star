# Near(?a: block, ?b: block) — two different blocks whose centres are less than 0.1 apart.
import math
from typing import Optional, Sequence


def holds(state: State, objects: Sequence[Object]) -> bool:
    a, b = objects
    if a is b:
        return False
    dx = state.get(a, "x") - state.get(b, "x")
    dy = state.get(a, "y") - state.get(b, "y")
    dist: Optional[float] = math.sqrt(dx ** 2 + dy**2)
    if dist is None:
        return False
    return 0.0 <= dist < 0.1 and all(v is not None for v in [dx, dy])
