#!/usr/bin/env python3
"""Runs pyperplan on one task for `vispred bench plan`, through its Python API.

The work is the `pyperplan` command's (read, ground, search), with three differences:
  * a `goalcount` heuristic (unsatisfied goal atoms; pyperplan has none) is offered beside
    pyperplan's own;
  * the plan goes to --plan-file, not beside the problem;
  * the last line is one the bench reads:
        RESULT expansions=N plan_length=N search_time=S total_time=S
    where expansions is pyperplan's own count (-1 if it logged none), plan_length is -1
    without a plan, search_time covers reading, grounding and search, and total_time adds
    the imports.
Exit code 0 with a plan, 12 without (as Fast Downward and vispred when the search ends).

  python3 scripts/pyperplan_run.py [-s gbf] [-H hff] DOMAIN PROBLEM [--plan-file FILE]

Needs pyperplan (scripts/bench-setup.sh installs it) and the standard library.
"""
import argparse
import logging
import re
import sys
import time

STARTED = time.perf_counter()

from pyperplan import planner  # noqa: E402  (the imports are part of total_time)
from pyperplan.heuristics.heuristic_base import Heuristic  # noqa: E402

# Searches that take no heuristic.
UNINFORMED = {"bfs", "ids", "sat"}


class GoalCount(Heuristic):
    """The number of goal atoms a state lacks."""

    def __init__(self, task):
        super().__init__()
        self.goal = frozenset(task.goals)

    def __call__(self, node):
        return len(self.goal - node.state)


class ExpansionCount(logging.Handler):
    """Keeps the figure of pyperplan's "N Nodes expanded" log line."""

    LINE = re.compile(r"(\d+) Nodes expanded")

    def __init__(self):
        super().__init__(level=logging.INFO)
        self.value = -1

    def emit(self, record):
        found = self.LINE.search(record.getMessage())
        if found:
            self.value = int(found.group(1))


def main():
    heuristics = {**planner.HEURISTICS, "goalcount": GoalCount}
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("domain")
    ap.add_argument("problem")
    ap.add_argument("-s", "--search", choices=sorted(planner.SEARCHES), default="gbf")
    ap.add_argument("-H", "--heuristic", choices=sorted(heuristics), default="hff")
    ap.add_argument("--plan-file")
    args = ap.parse_args()

    expansions = ExpansionCount()
    log = logging.getLogger()
    log.setLevel(logging.INFO)
    log.addHandler(expansions)

    heuristic = None if args.search in UNINFORMED else heuristics[args.heuristic]
    began = time.perf_counter()
    plan = planner.search_plan(args.domain, args.problem, planner.SEARCHES[args.search], heuristic)
    ended = time.perf_counter()
    if plan is not None and args.plan_file:
        planner.write_solution(plan, args.plan_file)
    length = -1 if plan is None else len(plan)
    print(
        f"RESULT expansions={expansions.value} plan_length={length} "
        f"search_time={ended - began:.6f} total_time={ended - STARTED:.6f}"
    )
    return 0 if plan is not None else 12


if __name__ == "__main__":
    sys.exit(main())
