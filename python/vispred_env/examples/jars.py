"""Jars: the example world of the environment protocol, and the template to copy.

Run it with ``python3 -m vispred_env.examples.jars`` (it then speaks the protocol on standard
input and output), check it with ``python3 -m vispred_env.check "python3 -m
vispred_env.examples.jars"`` and learn a model of it with ``vispred learn --env-cmd "python3
-m vispred_env.examples.jars"``.

The world
---------
A robot above a table stores items in jars. Objects, in task order:

- ``robot`` (type ``robot``): features ``x``, ``y`` (the gripper's position) and
  ``hand_empty`` (1.0 when it holds nothing, else 0.0), all visible.
- ``item0`` ... (type ``item``): first the *free* items the goal names, standing on the table,
  then one *distractor* item per full jar, already inside it. Features ``x``, ``y`` (centre)
  and ``held`` (1.0 while the robot holds it), visible.
- ``jar0`` ... (type ``jar``): features ``x``, ``y`` (centre), visible, and ``closed``, HIDDEN:
  whether a lid is on shows only in the image.

Every type also declares ``bbox_left``, ``bbox_right``, ``bbox_upper``, ``bbox_lower``
(visible), which vispred fills from the render's mask; the world sends 0 for them.

Counts (setting ``num_items`` / ``num_jars``, value ``auto`` by default):

- free items: 1 or 2 in training tasks, 2 or 3 in test tasks (equally likely); a number
  overrides both splits (1-6);
- jars: free items + 2, a number overrides both splits (at least the free items, at most 6).
  Of the jars, one per free item is open and empty; of the others, half (rounded up) are
  closed and empty, the rest are open and *full* (holding a distractor item). With the
  defaults every task has one closed and one full jar. Which jar is which, and where jars and
  free items stand along the table, is drawn at random, so names tell nothing.

Every task is solvable (there is an open empty jar for every free item). The goal is
``Stored(i)`` for every free item ``i``.

Skills:

- ``Pick(robot, item)``: the robot takes the item from the table. Fails with "the hand is not
  empty" or "the item is inside a jar".
- ``PutIn(robot, item, jar)``: the robot drops the held item into the jar. Fails with "the
  robot is not holding the item", "the jar's lid is closed" or "the jar is full".

The initial model (``initial_model``) knows ``HandEmpty``, ``Holding``, ``InJar`` and ``Stored``
(the given predicates Ψ0, decided by ``classify_given`` from the truth) and the HLAs Pick and
PutIn without anything about lids or full jars: that is what the learner has to find.

Rendering: a 320 x 200 side view. A brown table band at the bottom; jars as glass rectangles
standing on it (walls and bottom darker), a closed jar with a dark lid bar on top; items as
coloured squares (red, green, blue, yellow, orange) on the table, inside a jar's rectangle, or
between the fingers of the grey gripper, which hangs from the top edge. The mask comes from the
same drawing; coverage is sent. ``perceive`` answers from the truth: ``inside(item, jar)``,
``holding(robot, item)``, ``left_of``/``right_of`` (by ``x``), ``open``/``closed`` and
``empty``/``filled`` (jars), ``on_table`` (items) and ``colour`` (any object, the nearest colour
name of its drawn colour); any other question gets an ``{"error": ...}`` answer.

Tasks are drawn from ``random.Random("vispred-jars/SPLIT/SEED")`` one after another, so the same
call gives the same tasks, the first k of n are the tasks of n = k, and train and test tasks
of a seed differ. Only ``Random.random()`` is used, whose sequence Python keeps stable across
versions. The handle is the whole state as JSON (``encode_handle``), so every handle stays
valid across restarts. 10 training tasks per seed (the world is small; the paper's worlds use
5-20) and 50 test tasks.

Copying it
----------
Keep the shape: a class derived from :class:`vispred_env.Environment` with one method per
call, the state as a plain JSON-serialisable dict turned into the handle with
:func:`vispred_env.encode_handle`, a strict loader that raises
:func:`vispred_env.bad_state` for anything that is not one of your states, tasks drawn from a
per-call seeded generator, and ``serve(YourWorld)`` under ``if __name__ == "__main__"``.
"""

import math
import random
from typing import Any, Dict, List, Optional, Tuple

from ..env import (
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
from ..images import Canvas, render_result
from ..protocol import BBOX_FEATURES, COLOURS, COLOUR_REFERENCE, nearest_colour
from ..server import serve

__all__ = ["JarsWorld", "main"]

# --- geometry (pixels: origin top-left; world: x in [0, 1] left to right, y height above the
# table in units of the table top's pixel height) ------------------------------------------------

WIDTH, HEIGHT = 320, 200
TABLE_TOP = 150  # pixel row of the table's surface
SLOT_PX = 36  # the least image width per object along the table
JAR_W, JAR_H, JAR_WALL = 26, 44, 3
LID_H = 7
ITEM = 12
ROBOT_X, ROBOT_Y = 0.5, 0.8
PALM_Y = 30  # pixel row where the palm ends and the fingers begin (for ROBOT_Y)

BACKGROUND = (236, 238, 242)
TABLE = (120, 78, 40)
TABLE_EDGE = (92, 58, 28)
JAR_WALLS = (110, 150, 190)
JAR_GLASS = (210, 225, 240)
LID = (40, 40, 40)
ROBOT = (128, 128, 128)
ITEM_COLOURS = ("red", "green", "blue", "yellow", "orange")


def _ref_rgb(name: str) -> Tuple[int, int, int]:
    r, g, b = COLOUR_REFERENCE[name]
    return (int(round(r * 255)), int(round(g * 255)), int(round(b * 255)))


def _world_y(pixel_row: float) -> float:
    return round((TABLE_TOP - pixel_row) / TABLE_TOP, 4)


def _pixel_y(world_y: float) -> float:
    return TABLE_TOP - world_y * TABLE_TOP


ITEM_ON_TABLE_Y = _world_y(TABLE_TOP - ITEM / 2)
ITEM_IN_JAR_Y = _world_y(TABLE_TOP - JAR_WALL - ITEM / 2)
JAR_Y = _world_y(TABLE_TOP - JAR_H / 2)
HELD_DY = round((PALM_Y + 4 + ITEM / 2 - _pixel_y(ROBOT_Y)) / TABLE_TOP, 4)

ROBOT_FEATURES = ["x", "y", "hand_empty"] + list(BBOX_FEATURES)
ITEM_FEATURES = ["x", "y", "held"] + list(BBOX_FEATURES)
JAR_FEATURES: List[Any] = ["x", "y"] + list(BBOX_FEATURES) + [hidden("closed")]

SKILLS: Dict[str, Tuple[str, Tuple[str, ...]]] = {
    "pick": ("Pick", ("robot", "item")),
    "putin": ("PutIn", ("robot", "item", "jar")),
}
GIVEN: Dict[str, Tuple[str, Tuple[str, ...]]] = {
    "handempty": ("HandEmpty", ("robot",)),
    "holding": ("Holding", ("robot", "item")),
    "injar": ("InJar", ("item", "jar")),
    "stored": ("Stored", ("item",)),
}

INITIAL_MODEL = """\
; Jars, the initial model: the given predicates and the HLAs as far as they are known.
; PutIn knows nothing of lids or full jars.
(define (domain jars-initial)
  (:requirements :strips :typing)
  (:types robot item jar)
  (:predicates
    (HandEmpty ?r - robot)
    (Holding ?r - robot ?i - item)
    (InJar ?i - item ?j - jar)
    (Stored ?i - item))

  ;; vispred: skill Pick ?r ?i
  (:action Pick
    :parameters (?r - robot ?i - item)
    :precondition (and (HandEmpty ?r))
    :effect (and (Holding ?r ?i) (not (HandEmpty ?r))))

  ;; vispred: skill PutIn ?r ?i ?j
  (:action PutIn
    :parameters (?r - robot ?i - item ?j - jar)
    :precondition (and (Holding ?r ?i))
    :effect (and (InJar ?i ?j) (Stored ?i) (HandEmpty ?r) (not (Holding ?r ?i)))))
"""

SUMMARY = (
    "A robot stores items in jars standing on a table. A goal asks for some items to be "
    "Stored, that is inside any jar: pick an item from the table, put it into a jar. A jar "
    "takes one item. Some jars are closed: the lid shows only in the image (a dark bar on top "
    "of the jar; the feature closed is hidden), and putting an item into a closed jar fails. "
    "Some jars already hold an item, which the image and the items' positions show, and putting "
    "another item into a full jar fails."
)

_ROBOT_KEYS = {"name", "x", "y", "holding"}
_ITEM_KEYS = {"name", "x", "colour", "in"}
_JAR_KEYS = {"name", "x", "closed"}


# --- randomness: only Random.random(), whose sequence is stable across Python versions --------


def _below(rng: random.Random, n: int) -> int:
    return min(n - 1, int(rng.random() * n))


def _shuffle(rng: random.Random, xs: List[Any]) -> None:
    for i in range(len(xs) - 1, 0, -1):
        j = _below(rng, i + 1)
        xs[i], xs[j] = xs[j], xs[i]


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class JarsWorld(Environment):
    """The jars world (see the module's documentation)."""

    def __init__(self) -> None:
        self.num_items: Optional[int] = None  # None: by split
        self.num_jars: Optional[int] = None  # None: free items + 2

    # -- describe --------------------------------------------------------------------------

    def describe(self, settings: Dict[str, str]) -> Dict[str, JSON]:
        check_settings(settings, ("num_items", "num_jars"))
        num_items: Optional[int] = None
        num_jars: Optional[int] = None
        raw_items = settings.get("num_items", "auto").strip()
        if raw_items != "auto":
            num_items = int_setting("num_items", raw_items, 1, 6)
        raw_jars = settings.get("num_jars", "auto").strip()
        if raw_jars != "auto":
            least = num_items if num_items is not None else 3
            num_jars = int_setting("num_jars", raw_jars, least, 10)
        self.num_items, self.num_jars = num_items, num_jars
        return description(
            name="jars",
            summary=SUMMARY,
            types=[
                obj_type("robot", ROBOT_FEATURES),
                obj_type("item", ITEM_FEATURES),
                obj_type("jar", JAR_FEATURES),
            ],
            skills=[skill("Pick", "robot", "item"), skill("PutIn", "robot", "item", "jar")],
            goal_predicates=[predicate("Stored", "item")],
            initial_model=INITIAL_MODEL,
            settings=[
                setting(
                    "num_items",
                    "auto" if num_items is None else str(num_items),
                    "free items per task: auto = 1-2 in training tasks, 2-3 in test tasks; "
                    "a number (1-6) for both splits",
                ),
                setting(
                    "num_jars",
                    "auto" if num_jars is None else str(num_jars),
                    "jars per task: auto = free items + 2 (one closed, one full); a number "
                    "(free items to 10) for both splits",
                ),
            ],
            max_skill_calls=30,
            num_tasks={"train": 10, "test": 50},
            perceive=True,
        )

    # -- tasks -----------------------------------------------------------------------------

    def tasks(self, split: str, n: int, seed: int) -> List[Dict[str, JSON]]:
        rng = random.Random("vispred-jars/%s/%d" % (split, seed))
        return [self._task(rng, split) for _ in range(n)]

    def _task(self, rng: random.Random, split: str) -> Dict[str, JSON]:
        if self.num_items is not None:
            k = self.num_items
        else:
            k = (1 if split == "train" else 2) + _below(rng, 2)
        m = self.num_jars if self.num_jars is not None else k + 2
        m = max(m, k)
        extra = m - k
        closed, full = (extra + 1) // 2, extra // 2
        roles = ["open"] * k + ["closed"] * closed + ["full"] * full
        _shuffle(rng, roles)
        # Slots along the table for the jars and the free items, in random order.
        slots = m + k
        order = list(range(slots))
        _shuffle(rng, order)
        xs = [round((i + 0.5) / slots, 4) for i in order]
        jar_xs, item_xs = xs[:m], xs[m:]
        # Colours: distinct while the palette lasts.
        palette = list(ITEM_COLOURS)
        colours: List[str] = []
        for _ in range(k + full):
            if not palette:
                palette = list(ITEM_COLOURS)
            colours.append(palette.pop(_below(rng, len(palette))))
        jars = [
            {"name": "jar%d" % j, "x": jar_xs[j], "closed": roles[j] == "closed"} for j in range(m)
        ]
        items: List[Dict[str, Any]] = [
            {"name": "item%d" % i, "x": item_xs[i], "colour": colours[i], "in": None} for i in range(k)
        ]
        full_jars = [j for j in range(m) if roles[j] == "full"]
        for d, j in enumerate(full_jars):
            items.append(
                {"name": "item%d" % (k + d), "x": jar_xs[j], "colour": colours[k + d], "in": "jar%d" % j}
            )
        s = {"robot": {"name": "robot", "x": ROBOT_X, "y": ROBOT_Y, "holding": None}, "items": items, "jars": jars}
        goal = [atom("Stored", "item%d" % i) for i in range(k)]
        return task(self._objects(s), self._state(s), goal, solvable=True)

    # -- state -----------------------------------------------------------------------------

    @staticmethod
    def _objects(s: Dict[str, Any]) -> List[Dict[str, JSON]]:
        out = [obj(s["robot"]["name"], "robot")]
        out += [obj(i["name"], "item") for i in s["items"]]
        out += [obj(j["name"], "jar") for j in s["jars"]]
        return out

    @staticmethod
    def _item_pos(s: Dict[str, Any], item: Dict[str, Any]) -> Tuple[float, float]:
        if item["in"] is not None:
            jar = next(j for j in s["jars"] if j["name"] == item["in"])
            return float(jar["x"]), ITEM_IN_JAR_Y
        if s["robot"]["holding"] == item["name"]:
            return float(s["robot"]["x"]), round(float(s["robot"]["y"]) - HELD_DY, 4)
        return float(item["x"]), ITEM_ON_TABLE_Y

    def _state(self, s: Dict[str, Any]) -> Dict[str, JSON]:
        zero = {b: 0.0 for b in BBOX_FEATURES}
        r = s["robot"]
        feats: Dict[str, Dict[str, float]] = {
            r["name"]: dict(x=r["x"], y=r["y"], hand_empty=1.0 if r["holding"] is None else 0.0, **zero)
        }
        for it in s["items"]:
            x, y = self._item_pos(s, it)
            feats[it["name"]] = dict(x=x, y=y, held=1.0 if r["holding"] == it["name"] else 0.0, **zero)
        for j in s["jars"]:
            feats[j["name"]] = dict(x=j["x"], y=JAR_Y, closed=1.0 if j["closed"] else 0.0, **zero)
        return state(encode_handle(s), feats)

    @staticmethod
    def _load(handle: str) -> Dict[str, Any]:
        """The state of a handle, checked strictly: anything else is not one of ours."""
        s = decode_handle(handle, dict)
        try:
            if set(s) != {"robot", "items", "jars"}:
                raise ValueError("keys")
            r, items, jars = s["robot"], s["items"], s["jars"]
            if not isinstance(r, dict) or set(r) != _ROBOT_KEYS or r["name"] != "robot":
                raise ValueError("robot")
            if not (_is_num(r["x"]) and _is_num(r["y"])):
                raise ValueError("robot position")
            if not isinstance(items, list) or not isinstance(jars, list) or not jars:
                raise ValueError("lists")
            jar_names = set()
            for j in jars:
                if not isinstance(j, dict) or set(j) != _JAR_KEYS:
                    raise ValueError("jar")
                if not (isinstance(j["name"], str) and _is_num(j["x"]) and isinstance(j["closed"], bool)):
                    raise ValueError("jar fields")
                jar_names.add(j["name"])
            item_names = set()
            used = set()
            for it in items:
                if not isinstance(it, dict) or set(it) != _ITEM_KEYS:
                    raise ValueError("item")
                if not (isinstance(it["name"], str) and _is_num(it["x"]) and it["colour"] in COLOURS):
                    raise ValueError("item fields")
                if it["in"] is not None:
                    if it["in"] not in jar_names or it["in"] in used:
                        raise ValueError("item container")
                    used.add(it["in"])
                item_names.add(it["name"])
            if len(jar_names) != len(jars) or len(item_names) != len(items):
                raise ValueError("duplicate names")
            held = r["holding"]
            if held is not None:
                it = next((i for i in items if i["name"] == held), None)
                if it is None or it["in"] is not None:
                    raise ValueError("holding")
        except (ValueError, KeyError, TypeError):
            raise bad_state("the state handle is not a jars state") from None
        out: Dict[str, Any] = s
        return out

    @staticmethod
    def _find(s: Dict[str, Any], name: str) -> Tuple[str, Dict[str, Any]]:
        """(type, record) of an object named ``name`` (case-insensitively), or raise KeyError."""
        n = name.lower()
        if s["robot"]["name"].lower() == n:
            return "robot", s["robot"]
        for it in s["items"]:
            if it["name"].lower() == n:
                return "item", it
        for j in s["jars"]:
            if j["name"].lower() == n:
                return "jar", j
        raise KeyError(name)

    @staticmethod
    def _contents(s: Dict[str, Any], jar: str) -> Optional[str]:
        return next((i["name"] for i in s["items"] if i["in"] == jar), None)

    # -- execute ---------------------------------------------------------------------------

    def execute(self, state: str, skill_name: str, args: List[str]) -> Dict[str, JSON]:
        s = self._load(state)
        known = SKILLS.get(skill_name.lower())
        if known is None:
            raise invalid_params("no skill named %r" % skill_name, "skill.name")
        name, params = known
        names = resolve_objects(args, params, self._objects(s))
        robot = s["robot"]
        if name == "Pick":
            item = self._find(s, names[1])[1]
            if robot["holding"] is not None:
                return failure("the hand is not empty")
            if item["in"] is not None:
                return failure("the item is inside a jar")
            robot["holding"] = item["name"]
            robot["x"] = item["x"]
        else:
            item = self._find(s, names[1])[1]
            jar = self._find(s, names[2])[1]
            if robot["holding"] != item["name"]:
                return failure("the robot is not holding the item")
            if jar["closed"]:
                return failure("the jar's lid is closed")
            if self._contents(s, jar["name"]) is not None:
                return failure("the jar is full")
            robot["holding"] = None
            robot["x"] = jar["x"]
            item["in"] = jar["name"]
        return success(self._state(s))

    # -- render ----------------------------------------------------------------------------

    def render(self, state: str) -> Dict[str, JSON]:
        s = self._load(state)
        names = [o["name"] for o in self._objects(s)]
        index = {n: i for i, n in enumerate(names)}
        # Wider for more objects, so that jars never overlap (fixed per task: it depends on the
        # object counts only).
        width = max(WIDTH, SLOT_PX * (len(s["items"]) + len(s["jars"])))
        c = Canvas(width, HEIGHT, BACKGROUND)
        c.fill_rect(0, TABLE_TOP, width, HEIGHT, TABLE)
        c.fill_rect(0, TABLE_TOP, width, TABLE_TOP + 3, TABLE_EDGE)
        for j in s["jars"]:
            k = index[j["name"]]
            px = j["x"] * width
            x0, x1 = px - JAR_W / 2, px + JAR_W / 2
            top = TABLE_TOP - JAR_H
            c.fill_rect(x0, top, x1, TABLE_TOP, JAR_WALLS, k)
            c.fill_rect(x0 + JAR_WALL, top, x1 - JAR_WALL, TABLE_TOP - JAR_WALL, JAR_GLASS, k)
            if j["closed"]:
                c.fill_rect(x0 - 2, top - LID_H, x1 + 2, top + 1, LID, k)
        robot = s["robot"]
        rx = robot["x"] * width
        palm = _pixel_y(robot["y"])
        k = index[robot["name"]]
        c.fill_rect(rx - 3, 0, rx + 3, palm - 6, ROBOT, k)
        c.fill_rect(rx - 13, palm - 6, rx + 13, palm, ROBOT, k)
        c.fill_rect(rx - 13, palm, rx - 10, palm + 17, ROBOT, k)
        c.fill_rect(rx + 10, palm, rx + 13, palm + 17, ROBOT, k)
        for it in s["items"]:
            x, y = self._item_pos(s, it)
            px, py = x * width, _pixel_y(y)
            c.fill_rect(px - ITEM / 2, py - ITEM / 2, px + ITEM / 2, py + ITEM / 2, _ref_rgb(it["colour"]), index[it["name"]])
        return render_result(c, names)

    # -- goal and given predicates ---------------------------------------------------------

    def _holds(self, s: Dict[str, Any], pred: str, args: List[str]) -> bool:
        robot = s["robot"]
        if pred == "HandEmpty":
            return robot["holding"] is None
        if pred == "Holding":
            return bool(robot["holding"] == args[1])
        item = self._find(s, args[0])[1]
        if pred == "InJar":
            return bool(item["in"] == args[1])
        return item["in"] is not None  # Stored

    def goal_holds(self, state: str, goal: List[Dict[str, JSON]]) -> bool:
        s = self._load(state)
        objects = self._objects(s)
        result = True
        for i, a in enumerate(goal):
            known = GIVEN.get(str(a["predicate"]).lower())
            if known is None:
                raise invalid_params("unknown predicate %r" % a["predicate"], "goal[%d].predicate" % i)
            pred, params = known
            args = resolve_objects(a["args"], params, objects, field="goal[%d].args" % i)
            result = result and self._holds(s, pred, args)
        return result

    def classify_given(self, state: str, predicates: List[str]) -> List[Dict[str, JSON]]:
        s = self._load(state)
        out: List[Dict[str, JSON]] = []
        robot = s["robot"]
        for i, p in enumerate(predicates):
            known = GIVEN.get(p.lower())
            if known is None:
                raise invalid_params("%r is not a given predicate" % p, "predicates[%d]" % i)
            pred = known[0]
            if pred == "HandEmpty" and robot["holding"] is None:
                out.append(atom("HandEmpty", robot["name"]))
            elif pred == "Holding" and robot["holding"] is not None:
                out.append(atom("Holding", robot["name"], robot["holding"]))
            elif pred == "InJar":
                out += [atom("InJar", it["name"], it["in"]) for it in s["items"] if it["in"] is not None]
            elif pred == "Stored":
                out += [atom("Stored", it["name"]) for it in s["items"] if it["in"] is not None]
        return out

    # -- perceive --------------------------------------------------------------------------

    def _colour_of(self, kind: str, rec: Dict[str, Any]) -> str:
        if kind == "item":
            return str(rec["colour"])
        return nearest_colour(JAR_GLASS if kind == "jar" else ROBOT)

    def perceive(self, state: str, questions: List[Dict[str, JSON]]) -> List[JSON]:
        s = self._load(state)
        answers: List[JSON] = []
        for qi, q in enumerate(questions):
            field = "questions[%d]" % qi
            args = q["args"]
            assert isinstance(args, list)
            found: List[Tuple[str, Dict[str, Any]]] = []
            for ai, a in enumerate(args):
                try:
                    found.append(self._find(s, str(a)))
                except KeyError:
                    raise invalid_params("no object named %r" % a, "%s.args[%d]" % (field, ai)) from None
            if "relation" in q:
                if len(found) != 2:
                    raise invalid_params("a relation takes two objects", field + ".args")
                answers.append(self._relation(s, str(q["relation"]), found[0], found[1]))
            else:
                if len(found) != 1:
                    raise invalid_params("a property takes one object", field + ".args")
                answers.append(self._property(s, str(q["property"]), q.get("colour"), found[0]))
        return answers

    def _x(self, s: Dict[str, Any], kind: str, rec: Dict[str, Any]) -> float:
        if kind == "item":
            return self._item_pos(s, rec)[0]
        return float(rec["x"])

    def _relation(
        self, s: Dict[str, Any], rel: str, a: Tuple[str, Dict[str, Any]], b: Tuple[str, Dict[str, Any]]
    ) -> JSON:
        (ka, ra), (kb, rb) = a, b
        if rel == "inside":
            if ka != "item" or kb != "jar":
                return answer_error("inside is judged for an item in a jar")
            return ra["in"] == rb["name"]
        if rel == "holding":
            if ka != "robot" or kb != "item":
                return answer_error("holding is judged for the robot and an item")
            return s["robot"]["holding"] == rb["name"]
        if rel in ("left_of", "right_of"):
            xa, xb = self._x(s, ka, ra), self._x(s, kb, rb)
            return xa < xb - 1e-9 if rel == "left_of" else xa > xb + 1e-9
        return answer_error("the jars world does not judge %s" % rel)

    def _property(self, s: Dict[str, Any], prop: str, colour: Any, a: Tuple[str, Dict[str, Any]]) -> JSON:
        kind, rec = a
        if prop in ("open", "closed"):
            if kind != "jar":
                return answer_error("only a jar is open or closed")
            return rec["closed"] == (prop == "closed")
        if prop in ("empty", "filled"):
            if kind != "jar":
                return answer_error("only a jar is empty or filled")
            full = self._contents(s, rec["name"]) is not None
            return full == (prop == "filled")
        if prop == "on_table":
            if kind != "item":
                return answer_error("on_table is judged for items")
            return rec["in"] is None and s["robot"]["holding"] != rec["name"]
        if prop == "colour":
            if colour not in COLOURS:
                return answer_error("%r is not a colour of the vocabulary" % (colour,))
            return self._colour_of(kind, rec) == colour
        return answer_error("the jars world does not judge %s" % prop)


def main() -> int:
    """Serve the jars world on standard input and output."""
    return serve(JarsWorld)


if __name__ == "__main__":
    raise SystemExit(main())
