"""Cover in PyBullet: a Franka Panda covers targets on a table with blocks.

Run it with ``python3 -m vispred_pybullet.cover`` (it speaks vispred's environment protocol on
standard input and output); learn it with ``vispred learn --env-cmd "python3 -m
vispred_pybullet.cover"``.

The world follows the paper's Cover (and vispred's kinematic ``cover``) in objects, features,
task distribution, goals, skills and given model; what differs is that skills are motions of
a simulated arm, so their outcomes come from the physics:

- Objects, in task order: ``robby`` (robot), ``table``, ``block0`` ..., ``target0`` .... The
  line the objects stand on runs along the world's y axis at x = 0.5 m, from y = -0.3 to
  0.3 m; ``pose_y_norm`` is the position on it from 0 to 1. Blocks are 0.036 m wide along the
  line (0.06 of it), 0.04 m deep and 0.06 m high; targets are 0.012 m wide (0.02 of it), flat
  marks on the table that only the camera sees. Block *i* and target *i* share a colour.
- Features (hidden ones in brackets): robot ``pose_y_norm``, ``pose_x``, ``pose_z`` (the grasp
  point, m), ``fingers`` (1 open, 0 closed: the gripper's command, closed from a grasp to
  the release); block
  [``is_block``], [``is_target``], [``width``], ``pose_y_norm``, [``grasp``] (-1 when not
  held, else the block's offset from the hand along the line, normalised); target
  [``is_block``], [``is_target``], [``width``], ``pose_y_norm``; every type the four
  ``bbox_*`` features, which vispred fills from the camera's segmentation mask. Poses are
  sent at a state estimator's resolution (1 mm for the hand, 1e-4 of the line for objects).
- Tasks: training 2 blocks and 2 targets, test 3 and 3. Blocks stand at random positions at
  least a block's width apart (plus 5 mm); targets at least 1.5 times the sum of the widths
  from every object placed before them, so they start uncovered. Goals cycle by task index:
  {Covers(block0, target0)}, {Covers(block1, target1)}, both.
- ``Pick(block)``: the arm moves above the block, opens, descends to it, closes the fingers on
  its upper part (across the line, so open fingers never reach a neighbour), and — only when
  both fingers touch the block — holds it and lifts it to 0.2 m, where the hand also starts.
  It fails when the block is already in the hand, when the fingers close on nothing, or when
  something already in the hand strikes another object on the way down. (The reference lets
  a Pick of the held block put it down where it is; here it is simply refused.)
- ``Place(block, target)``: with a block in the hand, the arm carries it above the target,
  lowers it to just above the table, opens and rises. As in the paper, the block placed is
  whichever block is held (the block argument is ignored). It fails when the hand holds
  nothing, and when the lowered block strikes another block (the target is covered, or a
  block stands too close to it).
- ``Covers(b, t)``, the goal and only given predicate: b rests on the table, not held, and its
  extent along the line contains the target's, within 1 cm across it.

The camera (TinyRenderer, 480 × 320) looks at the line from the front and above, from far
away through a narrow lens: objects at the same height show at the same image rows wherever
they stand on the line, and a held block shows raised, its lower half below the fingers.

A failed skill leaves the world as it was (the state before the call), and its reason goes to
standard error as one line ``failed: SKILL(ARGS): REASON`` (vispred keeps it in the run's
``env-stderr.log``). Each call rebuilds the
simulation from the handle (see :mod:`vispred_pybullet.sim`), which is the whole state as
JSON: poses rounded to 1e-6 m, the nine joint positions, and which block is held where.
"""

import math
import random
from typing import Any, Dict, List, Optional, Sequence, Tuple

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

__all__ = ["CoverWorld", "main"]

LINE_X = 0.5
Y_LO, Y_HI = -0.3, 0.3
LENGTH = Y_HI - Y_LO
BLOCK_W, TARGET_W = 0.06, 0.02  # along the line, normalised
BLOCK_HALF = (0.02, BLOCK_W * LENGTH / 2, 0.03)
TARGET_HALF = (0.015, TARGET_W * LENGTH / 2, 0.0008)
BLOCK_MASS = 0.05
TABLE_HALF = (0.35, 0.45, 0.025)
TABLE_CENTRE = (0.5, 0.0, -0.025)
CARRY_Z = 0.2
#: Where the hand starts: above the middle of the line at the height skills carry at, so that
#: its height does not tell a task's first state from the others.
HOME = (LINE_X, 0.0, CARRY_Z)
#: The block's centre height when it rests on the table, and 2 mm above it to let go at.
REST_Z = BLOCK_HALF[2]
RELEASE_Z = REST_Z + 0.002
GRASP_ABOVE = 0.02

WIDTH, HEIGHT = 480, 320
EYE = (2.97, 0.0, 1.51)
LOOK_AT = (0.46, 0.0, 0.06)
FOV = 9.2

PALETTE = ((0.9, 0.1, 0.1), (0.1, 0.8, 0.1), (0.1, 0.1, 0.9), (0.95, 0.9, 0.1))
TABLE_RGB = (0.93, 0.93, 0.93)
ROBOT_RGB = (0.5, 0.5, 0.5)

ROBOT_FEATURES = ["pose_y_norm", "pose_x", "pose_z", "fingers"] + list(BBOX_FEATURES)
BLOCK_FEATURES: List[Any] = [hidden("is_block"), hidden("is_target"), hidden("width"), "pose_y_norm"]
BLOCK_FEATURES += [hidden("grasp")] + list(BBOX_FEATURES)
TARGET_FEATURES: List[Any] = [hidden("is_block"), hidden("is_target"), hidden("width"), "pose_y_norm"]
TARGET_FEATURES += list(BBOX_FEATURES)

INITIAL_MODEL = """\
; Cover in PyBullet, the paper's initial model: only the goal predicate Covers; Pick has no
; preconditions or effects, Place only adds Covers.
(define (domain cover-initial)
  (:requirements :strips :typing)
  (:types robot table block target)
  (:predicates
    (Covers ?b - block ?t - target))

  ;; vispred: skill Pick ?b
  (:action Pick
    :parameters (?b - block)
    :precondition ()
    :effect (and))

  ;; vispred: skill Place ?b ?t
  (:action Place
    :parameters (?b - block ?t - target)
    :precondition ()
    :effect (and (Covers ?b ?t))))
"""

SUMMARY = (
    "Cover with a simulated Franka Panda (PyBullet): blocks and targets lie on one line across a "
    "table; the goal is to cover targets with blocks (Covers). Block i and target i share a "
    "colour. Pick(block) grasps a block with the fingers; Place(block, target) lowers whichever "
    "block is held onto the target and fails when it strikes another block. Test goals name the "
    "first two pairs only."
)

SETTINGS_DOC = {
    "train_blocks": "blocks (and as many targets) in a training task",
    "test_blocks": "blocks (and as many targets) in a test task",
}

Pose = List[float]  # x, y, z, qx, qy, qz, qw


def y_of(norm: float) -> float:
    return Y_LO + norm * LENGTH


def norm_of(y: float) -> float:
    return (y - Y_LO) / LENGTH


class World:
    """A decoded state: block poses, target positions (normalised), joints, the held block."""

    def __init__(
        self, blocks: List[Pose], targets: List[float], joints: List[float], hand: List[float], held: int, rel: Pose
    ):
        self.blocks = blocks
        self.targets = targets
        self.joints = joints
        self.hand = hand  # the grasp point (m), from the joints
        self.held = held
        self.rel = rel

    def handle(self) -> str:
        return encode_handle(
            {
                "blocks": [rounded(b) for b in self.blocks],
                "targets": rounded(self.targets),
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
            targets = [float(v) for v in d["targets"]]
            joints = [float(v) for v in d["joints"]]
            hand = [float(v) for v in d["hand"]]
            held = int(d["held"])
            rel = [float(v) for v in d["rel"]]
        except (KeyError, TypeError, ValueError):
            raise bad_state() from None
        ok = (
            0 < len(blocks) <= 8
            and len(targets) == len(blocks)
            and all(len(b) == 7 for b in blocks)
            and len(joints) == 9
            and len(hand) == 3
            and -1 <= held < len(blocks)
            and len(rel) == 7
            and all(math.isfinite(v) for v in joints + hand + rel + targets + [x for b in blocks for x in b])
        )
        if not ok:
            raise bad_state()
        return World(blocks, targets, joints, hand, held, rel)

    # --- truth ---------------------------------------------------------------------------

    def resting(self, b: int) -> bool:
        return self.held != b and self.blocks[b][2] < REST_Z + 0.01

    def covers(self, b: int, t: int) -> bool:
        if not self.resting(b):
            return False
        x, y = self.blocks[b][0], self.blocks[b][1]
        ty = y_of(self.targets[t])
        slack = (BLOCK_HALF[1] - TARGET_HALF[1]) + 1e-4
        return abs(y - ty) <= slack and abs(x - LINE_X) <= 0.01


class Scene:
    """A world built in the simulator: the bodies by object."""

    def __init__(self, sim: Sim, w: World):
        self.sim = sim
        self.table, self.robot = ensure_base(sim, TABLE_HALF, TABLE_CENTRE, TABLE_RGB, w.joints)
        self.targets = [
            sim.box(TARGET_HALF, (LINE_X, y_of(t), TARGET_HALF[2]), PALETTE[i % len(PALETTE)] + (1.0,), collide=False)
            for i, t in enumerate(w.targets)
        ]
        self.blocks = [
            sim.box(BLOCK_HALF, tuple(b[:3]), PALETTE[i % len(PALETTE)] + (1.0,), mass=BLOCK_MASS, orn=tuple(b[3:]))
            for i, b in enumerate(w.blocks)
        ]
        if w.held >= 0:
            sim.attach_at(self.blocks[w.held], tuple(w.rel[:3]), tuple(w.rel[3:]))

    def read(self, held: int) -> World:
        sim = self.sim
        blocks = []
        for b in self.blocks:
            pos, orn = sim.pose(b)
            blocks.append(list(pos) + list(orn))
        rel: Pose = [0.0] * 6 + [1.0]
        if held >= 0:
            pos, orn = sim.relative(self.blocks[held])
            rel = list(pos) + list(orn)
        targets = []
        for t in self.targets:
            pos, _ = sim.pose(t)
            targets.append(norm_of(pos[1]))
        return World(blocks, targets, sim.joints(), list(sim.hand()[0]), held, rel)


class CoverWorld(Environment):
    def __init__(self) -> None:
        self.sim = Sim()
        self.counts = {"train_blocks": 2, "test_blocks": 3}
        self._home: Optional[Tuple[List[float], List[float]]] = None
        self._tasks: Dict[Tuple[str, int, int], List[Dict[str, JSON]]] = {}

    # --- describe, tasks -----------------------------------------------------------------

    def describe(self, settings: Dict[str, str]) -> Dict[str, JSON]:
        check_settings(settings, SETTINGS_DOC)
        for key, value in settings.items():
            # Four blocks and four targets often leave no room for the targets' spacing.
            self.counts[key] = int_setting(key, value, 1, 3)
        return description(
            name="pybullet_cover",
            summary=SUMMARY,
            types=[
                obj_type("robot", ROBOT_FEATURES),
                obj_type("table", list(BBOX_FEATURES)),
                obj_type("block", BLOCK_FEATURES),
                obj_type("target", TARGET_FEATURES),
            ],
            skills=[skill("Pick", "block"), skill("Place", "block", "target")],
            goal_predicates=[predicate("Covers", "block", "target")],
            initial_model=INITIAL_MODEL,
            settings=[setting(k, str(self.counts[k]), SETTINGS_DOC[k]) for k in SETTINGS_DOC],
            max_skill_calls=200,
            num_tasks={"train": 5, "test": 50},
            perceive=True,
        )

    def home(self) -> Tuple[List[float], List[float]]:
        if self._home is None:
            self._home = home_joints(self.sim, HOME)
        return self._home

    def tasks(self, split: str, n: int, seed: int) -> List[Dict[str, JSON]]:
        rng = random.Random("vispred-pybullet-cover/%s/%d" % (split, seed))
        k = self.counts["train_blocks" if split == "train" else "test_blocks"]
        out = []
        for i in range(n):
            w = self.sample(rng, k)
            goals = [[(0, 0)], [(1, 1)], [(0, 0), (1, 1)]][i % 3]
            objects = [obj("robby", "robot"), obj("table", "table")]
            objects += [obj("block%d" % b, "block") for b in range(k)]
            objects += [obj("target%d" % t, "target") for t in range(k)]
            goal = [atom("Covers", "block%d" % b, "target%d" % t) for b, t in goals if b < k]
            out.append(task(objects, self.state_of(w), goal))
        return out

    def sample(self, rng: random.Random, k: int) -> World:
        """Blocks, then targets, each at a random position clear of those placed before; a
        layout that leaves no room for the next object is drawn again from the start."""
        for _ in range(1000):
            layout = self.layout(rng, k)
            if layout is not None:
                break
        else:
            raise RuntimeError("no layout of %d blocks and targets fits the line" % k)
        blocks = [[LINE_X, y_of(u), REST_Z, 0.0, 0.0, 0.0, 1.0] for u in layout[0]]
        targets = layout[1]
        joints, hand = self.home()
        return World(blocks, targets, list(joints), list(hand), -1, [0.0] * 6 + [1.0])

    def layout(self, rng: random.Random, k: int) -> Optional[Tuple[List[float], List[float]]]:
        """Block then target positions (normalised), or ``None`` when one found no room."""
        placed: List[Tuple[float, float]] = []  # (position, width), normalised
        kinds = (
            (BLOCK_W, lambda w: (BLOCK_W + w) / 2 + 0.01),  # blocks a block's width apart, plus 5 mm
            (TARGET_W, lambda w: 1.5 * (TARGET_W + w)),  # targets well clear of everything
        )
        for width, gap in kinds:
            for _ in range(k):
                for _ in range(1000):
                    u = width / 2 + rng.random() * (1 - width)
                    if all(abs(u - v) > gap(w) for v, w in placed):
                        placed.append((u, width))
                        break
                else:
                    return None
        return [u for u, _ in placed[:k]], [u for u, _ in placed[k:]]

    # --- states --------------------------------------------------------------------------

    def state_of(self, w: World) -> Dict[str, JSON]:
        sim_hand = w.hand
        # The learner reads poses at a state estimator's resolution (1 mm; 1e-4 of the line):
        # the arm's tracking error of a fraction of a millimetre is not something to learn.
        feats: Dict[str, Dict[str, float]] = {
            "robby": {
                "pose_y_norm": round(norm_of(sim_hand[1]), 3),
                "pose_x": round(sim_hand[0], 3),
                "pose_z": round(sim_hand[2], 3),
                # The gripper's command, as its controller reports it: closed from a grasp to
                # the release (the fingers' opening then depends on the block's size).
                "fingers": 0.0 if w.held >= 0 else 1.0,
            },
            "table": {},
        }
        for i, b in enumerate(w.blocks):
            grasp = -1.0 if w.held != i else norm_of(b[1]) - norm_of(sim_hand[1])
            feats["block%d" % i] = {
                "is_block": 1.0,
                "is_target": 0.0,
                "width": BLOCK_W,
                "pose_y_norm": round(norm_of(b[1]), 4),
                "grasp": grasp,
            }
        for i, t in enumerate(w.targets):
            feats["target%d" % i] = {
                "is_block": 0.0,
                "is_target": 1.0,
                "width": TARGET_W,
                "pose_y_norm": round(t, 4),
            }
        return state(w.handle(), finish_rows(feats))

    def objects_of(self, w: World) -> List[str]:
        k = len(w.blocks)
        return ["robby", "table"] + ["block%d" % i for i in range(k)] + ["target%d" % i for i in range(k)]

    def index(self, w: World, name: str, field: str) -> Tuple[str, int]:
        """The kind (robot, table, block, target) and number of the object ``name``."""
        n = name.lower()
        if n == "robby":
            return ("robot", 0)
        if n == "table":
            return ("table", 0)
        for kind in ("block", "target"):
            for i in range(len(w.blocks)):
                if n == "%s%d" % (kind, i):
                    return (kind, i)
        raise invalid_params("no object named %r" % name, field)

    # --- skills --------------------------------------------------------------------------

    def execute(self, handle: str, skill_name: str, args: List[str]) -> Dict[str, JSON]:
        w = World.load(handle)
        objects = [{"name": o, "type": self.index(w, o, "skill.args")[0]} for o in self.objects_of(w)]
        if skill_name == "Pick":
            (b,) = resolve_objects(args, ["block"], objects)
            outcome = self.pick(w, self.index(w, b, "skill.args[0]")[1])
        else:
            _, t = resolve_objects(args, ["block", "target"], objects)
            outcome = self.place(w, self.index(w, t, "skill.args[1]")[1])
        if isinstance(outcome, str):
            log_failure(skill_name, args, outcome)
            return failure(outcome)
        return success(self.state_of(outcome))

    def pick(self, w: World, b: int) -> "World | str":
        if w.held == b:
            return "the block is already in the hand"
        scene = Scene(self.sim, w)
        sim = scene.sim
        y = w.blocks[b][1]
        above = (LINE_X, y, CARRY_Z)
        held_body = scene.blocks[w.held] if w.held >= 0 else None
        sim.move(above)
        if held_body is None:
            sim.open_fingers()
        # The fingers take the block's upper half, so that its lower half shows below them
        # to the camera (which looks along the axis the fingers close on).
        grasp_at = (w.blocks[b][0], y, w.blocks[b][2] + GRASP_ABOVE)
        watch = (held_body, [scene.robot]) if held_body is not None else (scene.robot, [scene.blocks[b]])
        hit = sim.move(grasp_at, speed=0.2, watch=watch)
        if hit is not None:
            return "the %s struck %s on the way down" % (
                "block in the hand" if held_body is not None else "hand",
                self.name_of(scene, hit),
            )
        sim.close_fingers()
        body = scene.blocks[b]
        if not (sim.touching(scene.robot, body, 9) and sim.touching(scene.robot, body, 10)):
            return "the fingers closed on nothing"
        sim.attach(body)
        sim.move(above)
        if sim.pose(body)[0][2] < CARRY_Z - 0.05:
            return "the block slipped from the fingers"
        return scene.read(b)

    def place(self, w: World, t: int) -> "World | str":
        if w.held < 0:
            return "the hand holds nothing to place"
        scene = Scene(self.sim, w)
        sim = scene.sim
        body = scene.blocks[w.held]
        ty = y_of(w.targets[t])
        sim.move((LINE_X, ty, CARRY_Z))
        (bx, by, bz), _ = sim.pose(body)
        (hx, hy, hz), _ = sim.hand()
        down = (LINE_X - (bx - hx), ty - (by - hy), RELEASE_Z - (bz - hz))
        hit = sim.move(down, speed=0.2, watch=(body, [scene.robot]))
        if hit is not None:
            return "the block struck %s on the way down" % self.name_of(scene, hit)
        sim.detach()
        sim.open_fingers()
        sim.move((down[0], down[1], CARRY_Z))
        sim.step(48)
        out = scene.read(-1)
        if not out.resting(w.held):
            return "the block did not come to rest on the table"
        return out

    def name_of(self, scene: Scene, body: int) -> str:
        if body == scene.table:
            return "the table"
        if body in scene.blocks:
            return "block%d" % scene.blocks.index(body)
        if body == scene.robot:
            return "the robot"
        return "something"

    # --- truth ---------------------------------------------------------------------------

    def goal_holds(self, handle: str, goal: List[Dict[str, JSON]]) -> bool:
        w = World.load(handle)
        return all(self.covers_atom(w, a, "goal[%d]" % i) for i, a in enumerate(goal))

    def covers_atom(self, w: World, a: Dict[str, JSON], field: str) -> bool:
        if str(a["predicate"]).lower() != "covers" or len(a["args"]) != 2:
            raise invalid_params("Cover's only goal predicate is Covers(block, target)", field)
        kb, b = self.index(w, str(a["args"][0]), field + ".args[0]")
        kt, t = self.index(w, str(a["args"][1]), field + ".args[1]")
        if (kb, kt) != ("block", "target"):
            raise invalid_params("Covers takes a block and a target", field)
        return w.covers(b, t)

    def classify_given(self, handle: str, predicates: List[str]) -> List[Dict[str, JSON]]:
        w = World.load(handle)
        out: List[Dict[str, JSON]] = []
        if "covers" not in {p.lower() for p in predicates}:
            return out
        for b in range(len(w.blocks)):
            for t in range(len(w.targets)):
                if w.covers(b, t):
                    out.append(atom("Covers", "block%d" % b, "target%d" % t))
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
        if rel == "covers":
            return ka == "block" and kb == "target" and w.covers(ia, ib)
        if rel in ("on_top", "directly_on_top"):
            if (ka, kb) == ("block", "target"):
                return w.covers(ia, ib)
            if (ka, kb) == ("block", "table"):
                return w.resting(ia)
            return (ka, kb) == ("target", "table")
        if rel in ("left_of", "right_of"):
            ya, yb = self.y(w, a), self.y(w, b)
            if ya is None or yb is None:
                return answer_error("the table has no side")
            return ya < yb if rel == "left_of" else ya > yb
        if rel == "inside":
            return answer_error("nothing in Cover can be inside anything")
        return answer_error("not a relation of this world")

    def y(self, w: World, o: Tuple[str, int]) -> Optional[float]:
        kind, i = o
        if kind == "block":
            return w.blocks[i][1]
        if kind == "target":
            return y_of(w.targets[i])
        if kind == "robot":
            return w.hand[1]
        return None

    def property(self, w: World, prop: str, a: Tuple[str, int], colour: Optional[JSON]) -> JSON:
        kind, i = a
        fingers_open = w.held < 0
        if prop == "colour":
            return nearest_colour([int(round(v * 255)) for v in self.rgb(a)]) == colour
        if kind == "robot" and prop in ("open", "closed", "empty"):
            return fingers_open if prop == "open" else (not fingers_open if prop == "closed" else w.held < 0)
        if prop == "clear" and kind in ("block", "target"):
            return kind == "block" or not any(w.covers(b, i) for b in range(len(w.blocks)))
        if prop == "on_table" and kind in ("block", "target"):
            return kind == "target" or w.resting(i)
        return answer_error("a %s has no such property here" % kind)

    def rgb(self, o: Tuple[str, int]) -> Sequence[float]:
        kind, i = o
        if kind in ("block", "target"):
            return PALETTE[i % len(PALETTE)]
        return TABLE_RGB if kind == "table" else ROBOT_RGB

    # --- the camera ----------------------------------------------------------------------

    def render(self, handle: str) -> Dict[str, JSON]:
        w = World.load(handle)
        scene = Scene(self.sim, w)
        order = [scene.robot, scene.table] + scene.blocks + scene.targets
        return camera_result(self.sim, (WIDTH, HEIGHT), EYE, LOOK_AT, FOV, {b: i for i, b in enumerate(order)})

    def close(self) -> None:
        self.sim.close()


def main() -> None:
    serve(CoverWorld)


if __name__ == "__main__":
    main()

