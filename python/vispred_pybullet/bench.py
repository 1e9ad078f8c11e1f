"""Seconds per skill call and per render of the PyBullet worlds (docs/benchmarks.md).

``python -m vispred_pybullet.bench [TASKS]`` runs, in one process as vispred's child would,
a fixed sequence of skills on the first TASKS (default 10) test tasks of seed 10001 of each
world — successes and physics failures, each call rebuilding the scene from its handle — and
renders each task's initial state, then prints mean and median seconds per kind of call.
"""

import statistics
import sys
import time
from typing import Callable, Dict, List, Tuple

from vispred_env import JSON, Environment

from .blocks import BlocksWorld
from .blocks import World as BlocksState
from .cover import CoverWorld

Calls = List[Tuple[str, List[str], bool]]


def cover_calls(task: Dict[str, JSON]) -> Calls:
    """Pick, a Pick with a block in the hand (it strikes), Place, a Place with an empty hand."""
    return [
        ("Pick", ["block0"], True),
        ("Pick", ["block1"], False),
        ("Place", ["block0", "target0"], True),
        ("Place", ["block1", "target1"], False),
    ]


def blocks_calls(task: Dict[str, JSON]) -> Calls:
    """A Pick of a covered block (it strikes), Pick, PutOnTable, Pick again and Stack."""
    w = BlocksState.load(task["state"]["handle"])
    clear = [b for b in range(len(w.blocks)) if w.clear(b)]
    covered = [b for b in range(len(w.blocks)) if not w.clear(b)]
    calls: Calls = []
    if covered:
        calls.append(("Pick", ["robby", "block%d" % covered[0]], False))
    top = "block%d" % clear[0]
    calls += [("Pick", ["robby", top], True), ("PutOnTable", ["robby"], True), ("Pick", ["robby", top], True)]
    if len(clear) > 1:
        calls.append(("Stack", ["robby", "block%d" % clear[1]], True))
    return calls


def bench(name: str, world: Environment, calls: Callable[[Dict[str, JSON]], Calls], n: int) -> None:
    world.describe({})
    times: Dict[str, List[float]] = {}
    for t in world.tasks("test", n, 10001):
        handle = t["state"]["handle"]
        t0 = time.perf_counter()
        world.render(handle)
        times.setdefault("render", []).append(time.perf_counter() - t0)
        for skill_name, args, advance in calls(t):
            t0 = time.perf_counter()
            out = world.execute(handle, skill_name, args)
            dt = time.perf_counter() - t0
            times.setdefault("%s %s" % (skill_name, "ok" if out["success"] else "failed"), []).append(dt)
            if out["success"] and advance:
                handle = out["state"]["handle"]
    for kind, v in sorted(times.items()):
        print("%-8s %-18s n=%-3d mean %.3f s  median %.3f s" % (name, kind, len(v), statistics.mean(v), statistics.median(v)))


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    bench("cover", CoverWorld(), cover_calls, n)
    bench("blocks", BlocksWorld(), blocks_calls, n)


if __name__ == "__main__":
    main()
