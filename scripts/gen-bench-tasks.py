#!/usr/bin/env python3
"""Writes the generated planning benchmark sets of `benchmarks/pddl/generated/`.

Four sets, each a folder with its own `domain.pddl` and problems `p000.pddl`, ...:

  a         Blocksworld in plain STRIPS (four operators; clear, handempty and holding are
            fluents the operators keep up to date).
  b         the tasks of `a` with `clear` a derived predicate (nothing on the block), as
            the paper's Blocks model has it; the operators never touch `clear`.
  c         a Balance-like world: two plates and a table; `onplate` is derived as the
            closure of `on` over `onplatedirect`, tower heights are derived over level
            objects, and the goal `machine-on` needs both plates to carry towers of the
            same non-zero height.
  c_strips  the tasks of `c` in plain STRIPS: heights are counters over level objects that
            plate-aware operators move, so planners without derived predicates run them.

Blocks tasks have 5 or 6 blocks, random initial towers and random goal towers that differ
from them (every block is in the goal). Balance tasks put each block on plate1, plate2 or
the table, resampled while the plates already balance. The draws come from Python's
`random` seeded per task, so the same arguments give the same files byte for byte; the
committed sets are `--n 50 --seed 0` (the defaults):

  python3 scripts/gen-bench-tasks.py --out benchmarks/pddl/generated
  git diff --stat benchmarks/pddl/generated      # nothing: the sets are reproducible

Standard library only.
"""
import argparse
import random
from pathlib import Path

BLOCKS_STRIPS = """\
(define (domain blocksworld)
  (:requirements :strips :typing)
  (:types block)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block)
               (clear ?x - block) (handempty) (holding ?x - block))
  (:action pick-from-table
    :parameters (?x - block)
    :precondition (and (ontable ?x) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (ontable ?x)) (not (clear ?x)) (not (handempty))))
  (:action unstack
    :parameters (?x - block ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (clear ?y) (not (on ?x ?y)) (not (clear ?x)) (not (handempty))))
  (:action stack
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y))
    :effect (and (on ?x ?y) (clear ?x) (handempty) (not (holding ?x)) (not (clear ?y))))
  (:action put-on-table
    :parameters (?x - block)
    :precondition (and (holding ?x))
    :effect (and (ontable ?x) (clear ?x) (handempty) (not (holding ?x))))
)
"""

# A held block has nothing on it, so it is clear too: stack needs ?x and ?y distinct.
BLOCKS_DERIVED = """\
(define (domain blocksworld-derived)
  (:requirements :strips :typing :negative-preconditions :existential-preconditions
                 :equality :derived-predicates)
  (:types block)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block)
               (clear ?x - block) (handempty) (holding ?x - block))
  (:derived (clear ?x - block) (not (exists (?y - block) (on ?y ?x))))
  (:action pick-from-table
    :parameters (?x - block)
    :precondition (and (ontable ?x) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (ontable ?x)) (not (handempty))))
  (:action unstack
    :parameters (?x - block ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (on ?x ?y)) (not (handempty))))
  (:action stack
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y) (not (= ?x ?y)))
    :effect (and (on ?x ?y) (handempty) (not (holding ?x))))
  (:action put-on-table
    :parameters (?x - block)
    :precondition (and (holding ?x))
    :effect (and (ontable ?x) (handempty) (not (holding ?x))))
)
"""

# Levels l1..ln in a static succ chain count tower heights: (atlevel ?x ?n) says block ?x is
# the n-th of a plate's tower, (height ?p ?n) that the tower on ?p is n blocks high.
BALANCE_DERIVED = """\
(define (domain balance-derived)
  (:requirements :strips :typing :negative-preconditions :existential-preconditions
                 :disjunctive-preconditions :equality :derived-predicates)
  (:types block plate level)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block)
               (onplatedirect ?x - block ?p - plate)
               (handempty) (holding ?x - block) (machine-on)
               (lfirst ?n - level) (succ ?n - level ?m - level)
               (clear ?x - block) (plate-clear ?p - plate)
               (onplate ?x - block ?p - plate) (atlevel ?x - block ?n - level)
               (height ?p - plate ?n - level) (balanced))
  (:derived (clear ?x - block) (not (exists (?y - block) (on ?y ?x))))
  (:derived (plate-clear ?p - plate) (not (exists (?x - block) (onplatedirect ?x ?p))))
  (:derived (onplate ?x - block ?p - plate)
    (or (onplatedirect ?x ?p)
        (exists (?y - block) (and (on ?x ?y) (onplate ?y ?p)))))
  (:derived (atlevel ?x - block ?n - level)
    (or (and (lfirst ?n) (exists (?p - plate) (onplatedirect ?x ?p)))
        (exists (?y - block ?m - level) (and (on ?x ?y) (atlevel ?y ?m) (succ ?m ?n)))))
  (:derived (height ?p - plate ?n - level)
    (exists (?x - block) (and (onplate ?x ?p) (clear ?x) (atlevel ?x ?n))))
  (:derived (balanced)
    (exists (?p - plate ?q - plate ?n - level)
      (and (not (= ?p ?q)) (height ?p ?n) (height ?q ?n))))
  (:action pick-from-table
    :parameters (?x - block)
    :precondition (and (ontable ?x) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (ontable ?x)) (not (handempty))))
  (:action pick-from-plate
    :parameters (?x - block ?p - plate)
    :precondition (and (onplatedirect ?x ?p) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (onplatedirect ?x ?p)) (not (handempty))))
  (:action unstack
    :parameters (?x - block ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (on ?x ?y)) (not (handempty))))
  (:action stack
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y) (not (= ?x ?y)))
    :effect (and (on ?x ?y) (handempty) (not (holding ?x))))
  (:action put-on-table
    :parameters (?x - block)
    :precondition (and (holding ?x))
    :effect (and (ontable ?x) (handempty) (not (holding ?x))))
  (:action put-on-plate
    :parameters (?x - block ?p - plate)
    :precondition (and (holding ?x) (plate-clear ?p))
    :effect (and (onplatedirect ?x ?p) (handempty) (not (holding ?x))))
  (:action turn-machine-on
    :parameters ()
    :precondition (and (balanced) (handempty))
    :effect (and (machine-on)))
)
"""

# The same world without derived predicates: levels l0..ln, (height ?p ?n) a counter each
# plate operator moves by one, and onplate and intabletower kept as fluents.
BALANCE_STRIPS = """\
(define (domain balance-strips)
  (:requirements :strips :typing)
  (:types block plate level)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block)
               (onplatedirect ?x - block ?p - plate) (onplate ?x - block ?p - plate)
               (intabletower ?x - block) (clear ?x - block) (plate-clear ?p - plate)
               (handempty) (holding ?x - block) (machine-on)
               (height ?p - plate ?n - level) (succ ?n - level ?m - level)
               (lzero ?n - level) (nonzero ?n - level) (distinct ?p - plate ?q - plate))
  (:action pick-from-table
    :parameters (?x - block)
    :precondition (and (ontable ?x) (clear ?x) (handempty))
    :effect (and (holding ?x) (not (ontable ?x)) (not (clear ?x)) (not (handempty))
                 (not (intabletower ?x))))
  (:action put-on-table
    :parameters (?x - block)
    :precondition (and (holding ?x))
    :effect (and (ontable ?x) (clear ?x) (handempty) (intabletower ?x) (not (holding ?x))))
  (:action unstack-table-tower
    :parameters (?x - block ?y - block)
    :precondition (and (on ?x ?y) (clear ?x) (handempty) (intabletower ?x))
    :effect (and (holding ?x) (clear ?y) (not (on ?x ?y)) (not (clear ?x)) (not (handempty))
                 (not (intabletower ?x))))
  (:action stack-table-tower
    :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y) (intabletower ?y))
    :effect (and (on ?x ?y) (clear ?x) (handempty) (intabletower ?x)
                 (not (holding ?x)) (not (clear ?y))))
  (:action unstack-plate-tower
    :parameters (?x - block ?y - block ?p - plate ?n - level ?m - level)
    :precondition (and (on ?x ?y) (clear ?x) (handempty) (onplate ?x ?p)
                       (height ?p ?m) (succ ?n ?m))
    :effect (and (holding ?x) (clear ?y) (height ?p ?n)
                 (not (on ?x ?y)) (not (clear ?x)) (not (handempty))
                 (not (onplate ?x ?p)) (not (height ?p ?m))))
  (:action stack-plate-tower
    :parameters (?x - block ?y - block ?p - plate ?n - level ?m - level)
    :precondition (and (holding ?x) (clear ?y) (onplate ?y ?p) (height ?p ?n) (succ ?n ?m))
    :effect (and (on ?x ?y) (clear ?x) (handempty) (onplate ?x ?p) (height ?p ?m)
                 (not (holding ?x)) (not (clear ?y)) (not (height ?p ?n))))
  (:action put-on-plate
    :parameters (?x - block ?p - plate ?z - level ?o - level)
    :precondition (and (holding ?x) (plate-clear ?p) (height ?p ?z) (lzero ?z) (succ ?z ?o))
    :effect (and (onplatedirect ?x ?p) (onplate ?x ?p) (clear ?x) (handempty) (height ?p ?o)
                 (not (holding ?x)) (not (plate-clear ?p)) (not (height ?p ?z))))
  (:action pick-from-plate
    :parameters (?x - block ?p - plate ?z - level ?o - level)
    :precondition (and (onplatedirect ?x ?p) (clear ?x) (handempty)
                       (height ?p ?o) (lzero ?z) (succ ?z ?o))
    :effect (and (holding ?x) (plate-clear ?p) (height ?p ?z)
                 (not (onplatedirect ?x ?p)) (not (onplate ?x ?p)) (not (clear ?x))
                 (not (handempty)) (not (height ?p ?o))))
  (:action turn-machine-on
    :parameters (?p - plate ?q - plate ?n - level)
    :precondition (and (handempty) (distinct ?p ?q) (height ?p ?n) (height ?q ?n) (nonzero ?n))
    :effect (and (machine-on)))
)
"""

# Set name -> (domain name, domain text).
DOMAINS = {
    "a": ("blocksworld", BLOCKS_STRIPS),
    "b": ("blocksworld-derived", BLOCKS_DERIVED),
    "c": ("balance-derived", BALANCE_DERIVED),
    "c_strips": ("balance-strips", BALANCE_STRIPS),
}

# Seeds of task i: blocks tasks use BASE * seed + i, Balance tasks the same plus an offset,
# so that the two families draw from unrelated streams.
SEED_BASE = 100003
BALANCE_OFFSET = 50021
PLATES = ("plate1", "plate2")


def towers(blocks, rng, p_new):
    """Stacks the blocks, in a shuffled order, into towers (each listed bottom to top): the
    first block starts one, every later one starts a new tower with probability `p_new` and
    otherwise goes on top of a tower chosen at random."""
    order = list(blocks)
    rng.shuffle(order)
    result = []
    for k, block in enumerate(order):
        # The first block always starts a tower, without a draw.
        if k == 0 or rng.random() < p_new:
            result.append([block])
        else:
            rng.choice(result).append(block)
    return result


def stacked(tower):
    """The (on upper lower) atoms of a tower."""
    return [f"(on {upper} {lower})" for lower, upper in zip(tower, tower[1:])]


def on_table(tower_list):
    atoms = []
    for tower in tower_list:
        atoms.append(f"(ontable {tower[0]})")
        atoms += stacked(tower)
    return atoms


def tops(tower_list):
    return [f"(clear {tower[-1]})" for tower in tower_list]


def problem(name, domain, objects, init, goal):
    lines = "\n    ".join(init)
    goals = "\n    ".join(goal)
    return (
        f"(define (problem {name})\n  (:domain {domain})\n"
        f"  (:objects {objects})\n"
        f"  (:init\n    {lines})\n"
        f"  (:goal (and\n    {goals})))\n"
    )


def blocks_task(i, seed, p_new):
    """(blocks, initial towers, goal towers) of blocks task i."""
    rng = random.Random(seed * SEED_BASE + i)
    blocks = [f"b{k}" for k in range(rng.choice([5, 6]))]
    start = towers(blocks, rng, p_new)
    as_set = sorted(map(tuple, start))
    while True:
        goal = towers(blocks, rng, p_new)
        if sorted(map(tuple, goal)) != as_set:
            return blocks, start, goal


def balance_task(i, seed, p_new):
    """(blocks, {plate: its tower}, towers on the table) of Balance task i; the plates never
    start balanced (equal non-zero heights)."""
    rng = random.Random(seed * SEED_BASE + BALANCE_OFFSET + i)
    blocks = [f"b{k}" for k in range(rng.choice([5, 6]))]
    while True:
        order = list(blocks)
        rng.shuffle(order)
        plates = {p: [] for p in PLATES}
        table = []
        for block in order:
            r = rng.random()
            if r < 0.4:
                plates["plate1"].append(block)
            elif r < 0.8:
                plates["plate2"].append(block)
            else:
                table.append(block)
        heights = [len(plates[p]) for p in PLATES]
        if not (heights[0] == heights[1] and heights[0] > 0):
            break
    return blocks, plates, towers(table, rng, p_new) if table else []


def blocks_problems(i, seed, p_new):
    """{set: problem text} of blocks task i for sets a and b."""
    blocks, start, goal = blocks_task(i, seed, p_new)
    objects = " ".join(blocks) + " - block"
    name = f"blocks-{len(blocks)}-{i:03d}"
    init = ["(handempty)"] + sorted(on_table(start))
    goal_atoms = sorted(on_table(goal))
    # Only the STRIPS twin states which blocks are clear; in b it is derived.
    return {
        "a": problem(name, DOMAINS["a"][0], objects, init + sorted(tops(start)), goal_atoms),
        "b": problem(name, DOMAINS["b"][0], objects, init, goal_atoms),
    }


def balance_problems(i, seed, p_new):
    """{set: problem text} of Balance task i for sets c and c_strips."""
    blocks, plates, table = balance_task(i, seed, p_new)
    n = len(blocks)
    name = f"balance-{n}-{i:03d}"
    shared = ["(handempty)"] + sorted(on_table(table))
    for plate, tower in plates.items():
        if tower:
            shared.append(f"(onplatedirect {tower[0]} {plate})")
            shared += stacked(tower)

    def objects(levels):
        return " ".join(blocks) + " - block plate1 plate2 - plate " + " ".join(levels) + " - level"

    levels = [f"l{k}" for k in range(1, n + 1)]
    derived = shared + ["(lfirst l1)"] + [f"(succ {a} {b})" for a, b in zip(levels, levels[1:])]

    # The STRIPS twin spells out every fact c derives, and counts from l0.
    levels = [f"l{k}" for k in range(n + 1)]
    strips = shared + ["(lzero l0)"]
    strips += [f"(succ {a} {b})" for a, b in zip(levels, levels[1:])]
    strips += [f"(nonzero {level})" for level in levels[1:]]
    strips += ["(distinct plate1 plate2)", "(distinct plate2 plate1)"]
    strips += tops(table)
    strips += [f"(intabletower {block})" for tower in table for block in tower]
    for plate, tower in plates.items():
        strips.append(f"(height {plate} l{len(tower)})")
        if tower:
            strips.append(f"(clear {tower[-1]})")
            strips += [f"(onplate {block} {plate})" for block in tower]
        else:
            strips.append(f"(plate-clear {plate})")

    goal = ["(machine-on)"]
    return {
        "c": problem(name, DOMAINS["c"][0], objects(levels[1:]), derived, goal),
        "c_strips": problem(name, DOMAINS["c_strips"][0], objects(levels), strips, goal),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/pddl/generated"), help="where the set folders go")
    ap.add_argument("--n", type=int, default=50, help="problems per set")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--p-new-tower", type=float, default=0.3, help="chance that a block starts a new tower")
    ap.add_argument("--sets", default="a,b,c,c_strips", help="comma-separated: a, b, c, c_strips")
    args = ap.parse_args()
    sets = args.sets.split(",")
    unknown = [s for s in sets if s not in DOMAINS]
    if unknown:
        ap.error(f"unknown set(s) {', '.join(unknown)}; choose from {', '.join(DOMAINS)}")
    for s in sets:
        (args.out / s).mkdir(parents=True, exist_ok=True)
        (args.out / s / "domain.pddl").write_text(DOMAINS[s][1])
    for i in range(args.n):
        texts = blocks_problems(i, args.seed, args.p_new_tower)
        texts.update(balance_problems(i, args.seed, args.p_new_tower))
        for s in sets:
            (args.out / s / f"p{i:03d}.pddl").write_text(texts[s])
    print(f"wrote {args.n} problems in each of {', '.join(sets)} under {args.out}")


if __name__ == "__main__":
    main()
