"""Blocks in PyBullet: a Franka Panda rearranges piles of cubes on a table.

Run it with ``python3 -m vispred_pybullet.blocks``; learn it with ``vispred learn --env-cmd
"python3 -m vispred_pybullet.blocks"``.

The world follows the paper's Blocks (and vispred's kinematic ``blocks``) in objects,
features, task distribution, goals, skills and given model; skills are arm motions, so their
outcomes come from the physics:

- Objects, in task order: ``robby`` (robot), ``table``, ``block0`` .... Blocks are 0.045 m
  cubes standing in piles in a strip of the table: x from 0.475 to 0.525 m, y from -0.35 to
  0.35 m, the table's top at z = 0.
- Features (hidden ones in brackets): robot ``pose_x``, ``pose_y``, ``pose_z`` (the grasp
  point, m, to 1 mm), ``fingers`` (1 open, 0 closed); block ``pose_x``, ``pose_y``,
  ``pose_z`` (its centre, to 0.1 mm), [``held``], [``color_r``], [``color_g``],
  [``color_b``]; every type the four ``bbox_*`` features, which vispred fills from the
  camera's segmentation mask.
- Tasks: 3 or 4 blocks in training, 5 or 6 in test, equally likely. Block 0 starts a pile;
  each later block starts a new pile with probability 0.2 and otherwise goes on top of the
  current one; piles stand more than 0.09 m apart along y. Colours are random per block. The
  goal is another such partition: ``OnTable`` of each pile's bottom and ``On`` of each
  adjacent pair.
- ``Pick(robot, block)``: the arm moves above the block (0.38 m up), opens, descends, closes
  the fingers on it and — only when both fingers touch it — holds it and lifts. It fails when
  the block is already in the hand, when the hand strikes a block on the way down (the block
  is not clear, or a tall pile stands close beside it), when a block already in the hand
  strikes something, or when the fingers close on nothing.
- ``Stack(robot, block)``: with a block in the hand, the arm carries it above the other block
  and lowers it to 2 mm above the other's top, then opens and rises. It fails when the hand
  holds nothing, when the other block is the held one, and when the lowered block strikes
  something (the other block is not clear). Where the block then comes to rest is the
  physics' business.
- ``PutOnTable(robot)``: with a block in the hand, the skill's sampler (seeded from the state)
  draws spots in the strip until one is more than 0.09 m along y from every block (the held
  one's included) — 100 tries, else it fails — and the arm lowers the block there.
- ``On(a, b)``: neither held, a's centre within 1 cm of b's plus one block's height, on each
  axis. ``OnTable(b)``: not held, its centre within 1 cm of a block's half height. These are
  the goal and the given predicates.

A failed skill leaves the world as it was; its reason goes to standard error as one line
``failed: SKILL(ARGS): REASON``. Each call rebuilds the simulation from the handle (see
:mod:`vispred_pybullet.sim`).
"""

import hashlib
import math
import random
from typing import Any, Dict, List, Optional, Tuple

from vispred_env import (
    JSON,
    Environment,
    answer_error,
    atom,
    bad_state,
    check_settings,
    decode_handle,
    description,
    encode_handle,
    failure,
    hidden,
    int_setting,
    invalid_params,
    obj,
    obj_type,
    predicate,
    resolve_objects,
    setting,
    skill,
    state,
    success,
    task,
)
from vispred_env.protocol import BBOX_FEATURES, nearest_colour
from vispred_env.server import serve

from .sim import Sim, home_joints, rounded
from .world import answer_question, camera_result, ensure_base, finish_rows, log_failure

__all__ = ["BlocksWorld", "main"]

CUBE = 0.045
HALF = CUBE / 2
X_LO, X_HI = 0.475, 0.525
Y_LO, Y_HI = -0.35, 0.35
PILE_GAP = 2 * CUBE
TABLE_HALF = (0.35, 0.5, 0.025)
TABLE_CENTRE = (0.5, 0.0, -0.025)
CARRY_Z = 0.38
HOME = (0.5, 0.0, CARRY_Z)
GRASP_ABOVE = 0.01
DROP_GAP = 0.002
ON_TOL = 0.01
PUT_TRIES = 100

WIDTH, HEIGHT = 480, 320
LOOK_AT = (0.5, 0.0, 0.18)
EYE = (3.4, 0.0, 1.53)
FOV = 10.5
TABLE_RGB = (0.93, 0.93, 0.93)

ROBOT_FEATURES = ["pose_x", "pose_y", "pose_z", "fingers"] + list(BBOX_FEATURES)
BLOCK_FEATURES: List[Any] = ["pose_x", "pose_y", "pose_z", hidden("held")]
BLOCK_FEATURES += [hidden("color_r"), hidden("color_g"), hidden("color_b")] + list(BBOX_FEATURES)

INITIAL_MODEL = """\
; Blocks in PyBullet, the paper's initial model: the goal predicates On and OnTable, and
; operators without preconditions (the reference drops On/OnTable from Pick's on purpose).
(define (domain blocks-initial)
  (:requirements :strips :typing)
  (:types robot table block)
  (:predicates
    (On ?b - block ?o - block)
    (OnTable ?b - block))

  ;; vispred: skill Pick ?r ?b
  (:action PickFromTable
    :parameters (?b - block ?r - robot)
    :precondition ()
    :effect (and (not (OnTable ?b))))

  ;; vispred: skill PutOnTable ?r
  (:action PutOnTable
    :parameters (?b - block ?r - robot)
    :precondition ()
    :effect (and (OnTable ?b)))

  ;; vispred: skill Stack ?r ?o
  (:action Stack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition ()
    :effect (and (On ?b ?o)))

  ;; vispred: skill Pick ?r ?b
  (:action Unstack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition ()
    :effect (and (not (On ?b ?o)))))
"""

SUMMARY = (
    "Blocks with a simulated Franka Panda (PyBullet): cubes stand in piles on a table; the goal is "
    "another arrangement of piles, stated with On and OnTable for every block. Pick takes a block "
    "with the fingers (it fails when the hand strikes a block above it); Stack lowers the held block "
    "onto another; PutOnTable samples a spot at least 0.09 m (in y) from every block. Block colours "
    "are random; held is hidden."
)

SETTINGS_DOC = {
    "train_blocks": "blocks in a training task: 0 for the paper's 3 or 4, else that number",
    "test_blocks": "blocks in a test task: 0 for the paper's 5 or 6, else that number",
}

Pose = List[float]


class World:
    """A decoded state: block poses and colours, joints, the hand, the held block."""

    def __init__(
        self,
        blocks: List[Pose],
        colours: List[List[float]],
        joints: List[float],
        hand: List[float],
        held: int,
        rel: Pose,
    ):
        self.blocks = blocks
        self.colours = colours
        self.joints = joints
        self.hand = hand
        self.held = held
        self.rel = rel

    def handle(self) -> str:
        return encode_handle(
            {
                "blocks": [rounded(b) for b in self.blocks],
                "colours": [rounded(c, 4) for c in self.colours],
                "joints": rounded(self.joints),
                "hand": rounded(self.hand),
                "held": self.held,
                "rel": rounded(self.rel),
            }
        )

    @staticmethod
    def load(handle: str) -> "World":
        d = decode_handle(handle)
        try:
            blocks = [[float(v) for v in b] for b in d["blocks"]]
            colours = [[float(v) for v in c] for c in d["colours"]]
            joints = [float(v) for v in d["joints"]]
            hand = [float(v) for v in d["hand"]]
            held = int(d["held"])
            rel = [float(v) for v in d["rel"]]
        except (KeyError, TypeError, ValueError):
            raise bad_state() from None
        numbers = joints + hand + rel + [x for b in blocks for x in b] + [x for c in colours for x in c]
        ok = (
            0 < len(blocks) <= 12
            and len(colours) == len(blocks)
            and all(len(b) == 7 for b in blocks)
            and all(len(c) == 3 for c in colours)
            and len(joints) == 9
            and len(hand) == 3
            and -1 <= held < len(blocks)
            and len(rel) == 7
            and all(math.isfinite(v) for v in numbers)
        )
        if not ok:
            raise bad_state()
        return World(blocks, colours, joints, hand, held, rel)

    # --- truth ---------------------------------------------------------------------------

    def on(self, a: int, b: int) -> bool:
        if a == b or self.held in (a, b):
            return False
        pa, pb = self.blocks[a], self.blocks[b]
        return all(abs(pa[i] - pb[i] - (CUBE if i == 2 else 0.0)) <= ON_TOL for i in range(3))

    def on_table(self, b: int) -> bool:
        return self.held != b and abs(self.blocks[b][2] - HALF) <= ON_TOL

    def clear(self, b: int) -> bool:
        """Nothing is on b (a held block counts as clear, as in the paper's derived Clear)."""
        return not any(self.on(a, b) for a in range(len(self.blocks)))


class Scene:
    """A world built in the simulator: the bodies by object."""

    def __init__(self, sim: Sim, w: World):
        self.sim = sim
        self.table, self.robot = ensure_base(sim, TABLE_HALF, TABLE_CENTRE, TABLE_RGB, w.joints)
        self.blocks = [
            sim.box((HALF, HALF, HALF), tuple(b[:3]), tuple(c) + (1.0,), mass=0.05, orn=tuple(b[3:]))
            for b, c in zip(w.blocks, w.colours)
        ]
        if w.held >= 0:
            sim.attach_at(self.blocks[w.held], tuple(w.rel[:3]), tuple(w.rel[3:]))

    def read(self, w: World, held: int) -> World:
        sim = self.sim
        blocks = []
        for b in self.blocks:
            pos, orn = sim.pose(b)
            blocks.append(list(pos) + list(orn))
        rel: Pose = [0.0] * 6 + [1.0]
        if held >= 0:
            pos, orn = sim.relative(self.blocks[held])
            rel = list(pos) + list(orn)
        return World(blocks, w.colours, sim.joints(), list(sim.hand()[0]), held, rel)

    def name_of(self, body: int) -> str:
        if body == self.table:
            return "the table"
        if body in self.blocks:
            return "block%d" % self.blocks.index(body)
        return "the robot" if body == self.robot else "something"


def piles(rng: random.Random, n: int) -> List[List[int]]:
    """The paper's pile partition: consecutive indices, each later block a new pile with
    probability 0.2."""
    out: List[List[int]] = [[0]]
    for b in range(1, n):
        if rng.random() < 0.2:
            out.append([b])
        else:
            out[-1].append(b)
    return out


class BlocksWorld(Environment):
    def __init__(self) -> None:
        self.sim = Sim()
        self.counts = {"train_blocks": 0, "test_blocks": 0}
        self._home: Optional[Tuple[List[float], List[float]]] = None

    def describe(self, settings: Dict[str, str]) -> Dict[str, JSON]:
        check_settings(settings, SETTINGS_DOC)
        for key, value in settings.items():
            self.counts[key] = int_setting(key, value, 0, 7)
        return description(
            name="pybullet_blocks",
            summary=SUMMARY,
            types=[
                obj_type("robot", ROBOT_FEATURES),
                obj_type("table", list(BBOX_FEATURES)),
                obj_type("block", BLOCK_FEATURES),
            ],
            skills=[skill("Pick", "robot", "block"), skill("Stack", "robot", "block"), skill("PutOnTable", "robot")],
            goal_predicates=[predicate("On", "block", "block"), predicate("OnTable", "block")],
            initial_model=INITIAL_MODEL,
            settings=[setting(k, str(self.counts[k]), SETTINGS_DOC[k]) for k in SETTINGS_DOC],
            max_skill_calls=200,
            num_tasks={"train": 20, "test": 50},
            perceive=True,
        )

    def home(self) -> Tuple[List[float], List[float]]:
        if self._home is None:
            self._home = home_joints(self.sim, HOME)
        return self._home

    # --- tasks ---------------------------------------------------------------------------

    def tasks(self, split: str, n: int, seed: int) -> List[Dict[str, JSON]]:
        rng = random.Random("vispred-pybullet-blocks/%s/%d" % (split, seed))
        fixed = self.counts["train_blocks" if split == "train" else "test_blocks"]
        choices = (3, 4) if split == "train" else (5, 6)
        out = []
        for _ in range(n):
            k = fixed or choices[int(rng.random() * 2) % 2]
            start = piles(rng, k)
            while True:
                goal = piles(rng, k)
                if goal != start:
                    break
            w = self.sample(rng, start)
            objects = [obj("robby", "robot"), obj("table", "table")] + [obj("block%d" % b, "block") for b in range(k)]
            atoms = []
            for p in goal:
                atoms.append(atom("OnTable", "block%d" % p[0]))
                atoms += [atom("On", "block%d" % hi, "block%d" % lo) for lo, hi in zip(p, p[1:])]
            out.append(task(objects, self.state_of(w), atoms))
        return out

    def sample(self, rng: random.Random, start: List[List[int]]) -> World:
        """Each pile at a random spot clear of those before; a layout that leaves no room for
        the next pile is drawn again from the start."""
        k = sum(len(p) for p in start)
        blocks: List[Pose] = [[0.0] * 6 + [1.0] for _ in range(k)]
        for _ in range(1000):
            spots = self.spots(rng, len(start))
            if spots is not None:
                break
        else:
            raise RuntimeError("no layout of %d piles fits the table" % len(start))
        for p, (x, y) in zip(start, spots):
            for j, b in enumerate(p):
                blocks[b] = [x, y, HALF + CUBE * j, 0.0, 0.0, 0.0, 1.0]
        colours = [[rng.random(), rng.random(), rng.random()] for _ in range(k)]
        joints, hand = self.home()
        return World(blocks, colours, list(joints), list(hand), -1, [0.0] * 6 + [1.0])

    def spots(self, rng: random.Random, n: int) -> Optional[List[Tuple[float, float]]]:
        out: List[Tuple[float, float]] = []
        for _ in range(n):
            for _ in range(1000):
                x = X_LO + rng.random() * (X_HI - X_LO)
                y = Y_LO + rng.random() * (Y_HI - Y_LO)
                if all(abs(y - sy) > PILE_GAP for _, sy in out):
                    out.append((x, y))
                    break
            else:
                return None
        return out

    def state_of(self, w: World) -> Dict[str, JSON]:
        feats: Dict[str, Dict[str, float]] = {
            "robby": {
                "pose_x": round(w.hand[0], 3),
                "pose_y": round(w.hand[1], 3),
                "pose_z": round(w.hand[2], 3),
                # The gripper's command, as its controller reports it: closed from a grasp to
                # the release (the fingers' opening then depends on the block's size).
                "fingers": 0.0 if w.held >= 0 else 1.0,
            },
            "table": {},
        }
        for i, (b, c) in enumerate(zip(w.blocks, w.colours)):
            feats["block%d" % i] = {
                "pose_x": round(b[0], 4),
                "pose_y": round(b[1], 4),
                "pose_z": round(b[2], 4),
                "held": 1.0 if w.held == i else 0.0,
                "color_r": c[0],
                "color_g": c[1],
                "color_b": c[2],
            }
        return state(w.handle(), finish_rows(feats))

    def index(self, w: World, name: str, field: str) -> Tuple[str, int]:
        n = name.lower()
        if n == "robby":
            return ("robot", 0)
        if n == "table":
            return ("table", 0)
        for i in range(len(w.blocks)):
            if n == "block%d" % i:
                return ("block", i)
        raise invalid_params("no object named %r" % name, field)

    # --- skills --------------------------------------------------------------------------

    def execute(self, handle: str, skill_name: str, args: List[str]) -> Dict[str, JSON]:
        w = World.load(handle)
        names = ["robby", "table"] + ["block%d" % i for i in range(len(w.blocks))]
        objects = [{"name": o, "type": self.index(w, o, "skill.args")[0]} for o in names]
        if skill_name == "Pick":
            _, b = resolve_objects(args, ["robot", "block"], objects)
            outcome = self.pick(w, self.index(w, b, "skill.args[1]")[1])
        elif skill_name == "Stack":
            _, o = resolve_objects(args, ["robot", "block"], objects)
            outcome = self.stack(w, self.index(w, o, "skill.args[1]")[1])
        else:
            resolve_objects(args, ["robot"], objects)
            outcome = self.put_on_table(w, handle)
        if isinstance(outcome, str):
            log_failure(skill_name, args, outcome)
            return failure(outcome)
        return success(self.state_of(outcome))

    def pick(self, w: World, b: int) -> "World | str":
        if w.held == b:
            return "the block is already in the hand"
        scene = Scene(self.sim, w)
        sim = scene.sim
        x, y, z = w.blocks[b][:3]
        above = (x, y, CARRY_Z)
        held = scene.blocks[w.held] if w.held >= 0 else None
        sim.move(above)
        if held is None:
            sim.open_fingers()
        watch = (held, [scene.robot]) if held is not None else (scene.robot, [scene.blocks[b]])
        hit = sim.move((x, y, z + GRASP_ABOVE), speed=0.25, watch=watch)
        if hit is not None:
            what = "block in the hand" if held is not None else "hand"
            return "the %s struck %s on the way down" % (what, scene.name_of(hit))
        sim.close_fingers()
        body = scene.blocks[b]
        if not (sim.touching(scene.robot, body, 9) and sim.touching(scene.robot, body, 10)):
            return "the fingers closed on nothing"
        sim.attach(body)
        sim.move(above)
        if sim.pose(body)[0][2] < CARRY_Z - 0.1:
            return "the block slipped from the fingers"
        return scene.read(w, b)

    def lower_and_release(self, scene: Scene, w: World, x: float, y: float, bottom: float) -> "World | str":
        """Carries the held block above (x, y), lowers it until its bottom is DROP_GAP above
        ``bottom``, lets go and rises."""
        sim = scene.sim
        body = scene.blocks[w.held]
        sim.move((x, y, CARRY_Z))
        (bx, by, bz), _ = sim.pose(body)
        (hx, hy, hz), _ = sim.hand()
        down = (x - (bx - hx), y - (by - hy), bottom + HALF + DROP_GAP - (bz - hz))
        hit = sim.move(down, speed=0.25, watch=(body, [scene.robot]))
        if hit is not None:
            return "the block struck %s on the way down" % scene.name_of(hit)
        sim.detach()
        sim.open_fingers()
        sim.move((down[0], down[1], CARRY_Z))
        sim.step(48)
        return scene.read(w, -1)

    def stack(self, w: World, o: int) -> "World | str":
        if w.held < 0:
            return "the hand holds nothing to stack"
        if o == w.held:
            return "a block cannot be stacked on itself"
        scene = Scene(self.sim, w)
        x, y, z = w.blocks[o][:3]
        return self.lower_and_release(scene, w, x, y, z + HALF)

    def put_on_table(self, w: World, handle: str) -> "World | str":
        if w.held < 0:
            return "the hand holds nothing to put down"
        # The sampler is seeded from the state, so the same state gives the same spot.
        rng = random.Random(hashlib.sha256(handle.encode()).hexdigest())
        for _ in range(PUT_TRIES):
            x = X_LO + rng.random() * (X_HI - X_LO)
            y = Y_LO + rng.random() * (Y_HI - Y_LO)
            if all(abs(y - b[1]) > PILE_GAP for b in w.blocks):
                return self.lower_and_release(Scene(self.sim, w), w, x, y, 0.0)
        return "no spot on the table is clear of the blocks"

    # --- truth ---------------------------------------------------------------------------

    def goal_holds(self, handle: str, goal: List[Dict[str, JSON]]) -> bool:
        w = World.load(handle)
        return all(self.holds(w, a, "goal[%d]" % i) for i, a in enumerate(goal))

    def holds(self, w: World, a: Dict[str, JSON], field: str) -> bool:
        name = str(a["predicate"]).lower()
        args = [self.index(w, str(x), "%s.args[%d]" % (field, i)) for i, x in enumerate(a["args"])]
        if any(k != "block" for k, _ in args):
            raise invalid_params("On and OnTable take blocks", field)
        if name == "on" and len(args) == 2:
            return w.on(args[0][1], args[1][1])
        if name == "ontable" and len(args) == 1:
            return w.on_table(args[0][1])
        raise invalid_params("Blocks' goal predicates are On(block, block) and OnTable(block)", field)

    def classify_given(self, handle: str, predicates: List[str]) -> List[Dict[str, JSON]]:
        w = World.load(handle)
        n = len(w.blocks)
        out = []
        wanted = {p.lower() for p in predicates}
        if "on" in wanted:
            out += [atom("On", "block%d" % a, "block%d" % b) for a in range(n) for b in range(n) if w.on(a, b)]
        if "ontable" in wanted:
            out += [atom("OnTable", "block%d" % b) for b in range(n) if w.on_table(b)]
        return out

    def perceive(self, handle: str, questions: List[Dict[str, JSON]]) -> List[JSON]:
        w = World.load(handle)
        return [self.answer(w, q, "questions[%d]" % i) for i, q in enumerate(questions)]

    def answer(self, w: World, q: Dict[str, JSON], field: str) -> JSON:
        return answer_question(
            q,
            field,
            lambda name, f: self.index(w, name, f),
            lambda rel, a, b: self.relation(w, rel, a, b),
            lambda prop, a, colour: self.property(w, prop, a, colour),
        )

    def relation(self, w: World, rel: str, a: Tuple[str, int], b: Tuple[str, int]) -> JSON:
        (ka, ia), (kb, ib) = a, b
        if rel == "holding":
            return ka == "robot" and kb == "block" and w.held == ib
        if rel in ("on_top", "directly_on_top"):
            if (ka, kb) == ("block", "table"):
                return w.on_table(ia) if rel == "directly_on_top" else w.held != ia
            if (ka, kb) == ("block", "block"):
                if rel == "directly_on_top":
                    return w.on(ia, ib)
                return self.above_in_pile(w, ia, ib)
            return False
        if rel in ("left_of", "right_of", "above", "below"):
            pa, pb = self.pos(w, a), self.pos(w, b)
            if pa is None or pb is None:
                return answer_error("the table has no position")
            if rel == "left_of":
                return pa[1] < pb[1]
            if rel == "right_of":
                return pa[1] > pb[1]
            return pa[2] > pb[2] if rel == "above" else pa[2] < pb[2]
        if rel == "inside":
            return answer_error("nothing in Blocks can be inside anything")
        return answer_error("not a relation of this world")

    def above_in_pile(self, w: World, a: int, b: int) -> bool:
        """a is on b, directly or with blocks between."""
        seen = {a}
        cur = a
        while True:
            below = [o for o in range(len(w.blocks)) if o not in seen and w.on(cur, o)]
            if not below:
                return False
            if below[0] == b:
                return True
            cur = below[0]
            seen.add(cur)

    def pos(self, w: World, o: Tuple[str, int]) -> Optional[List[float]]:
        kind, i = o
        if kind == "block":
            return w.blocks[i][:3]
        if kind == "robot":
            return w.hand
        return None

    def property(self, w: World, prop: str, a: Tuple[str, int], colour: Optional[JSON]) -> JSON:
        kind, i = a
        fingers_open = w.held < 0
        if prop == "colour":
            rgb = w.colours[i] if kind == "block" else (TABLE_RGB if kind == "table" else (0.5, 0.5, 0.5))
            return nearest_colour([int(round(v * 255)) for v in rgb]) == colour
        if kind == "robot" and prop in ("open", "closed", "empty"):
            return fingers_open if prop == "open" else (not fingers_open if prop == "closed" else w.held < 0)
        if kind == "block" and prop == "clear":
            return w.clear(i)
        if kind == "block" and prop == "on_table":
            return w.on_table(i)
        return answer_error("a %s has no such property here" % kind)

    # --- the camera ----------------------------------------------------------------------

    def render(self, handle: str) -> Dict[str, JSON]:
        w = World.load(handle)
        scene = Scene(self.sim, w)
        order = [scene.robot, scene.table] + scene.blocks
        return camera_result(self.sim, (WIDTH, HEIGHT), EYE, LOOK_AT, FOV, {b: i for i, b in enumerate(order)})

    def close(self) -> None:
        self.sim.close()


def main() -> None:
    serve(BlocksWorld)


if __name__ == "__main__":
    main()
