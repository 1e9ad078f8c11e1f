"""The example world: tasks, skills and their failures, render, perceive, given predicates."""

import json
import unittest

import support  # noqa: F401  (sys.path)
from vispred_env import ProtocolError, nearest_colour, read_png, unb64
from vispred_env.examples.jars import JarsWorld
from vispred_env.server import pddl_predicates


def q_rel(rel, a, b):
    return {"relation": rel, "args": [a, b]}


def q_prop(prop, a, colour=None):
    q = {"property": prop, "args": [a]}
    if colour is not None:
        q["colour"] = colour
    return q


class World(unittest.TestCase):
    def setUp(self):
        self.w = JarsWorld()
        self.d = self.w.describe({})

    # -- helpers ------------------------------------------------------------------------------

    def truth(self, handle):
        return json.loads(handle)

    def roles(self, handle):
        """Per jar name: "closed", "full" or "open"."""
        s = self.truth(handle)
        full = {i["in"] for i in s["items"] if i["in"]}
        return {j["name"]: "closed" if j["closed"] else ("full" if j["name"] in full else "open") for j in s["jars"]}

    def ok(self, handle, name, *args):
        r = self.w.execute(handle, name, list(args))
        self.assertTrue(r["success"], r)
        return r["state"]["handle"]

    def fails(self, handle, name, *args):
        r = self.w.execute(handle, name, list(args))
        self.assertFalse(r["success"], r)
        self.assertNotIn("state", r)
        return r["reason"]

    def first_task(self, **settings):
        if settings:
            self.w.describe({k: str(v) for k, v in settings.items()})
        return self.w.tasks("train", 1, 3)[0]

    # -- describe -----------------------------------------------------------------------------

    def test_describe(self):
        d = self.d
        self.assertEqual(d["protocol"], 1)
        types = {t["name"]: t for t in d["types"]}
        self.assertEqual(sorted(types), ["item", "jar", "robot"])
        jar = {f["name"]: f["visible"] for f in types["jar"]["features"]}
        self.assertIs(jar["closed"], False)
        for t in types.values():
            feats = {f["name"]: f["visible"] for f in t["features"]}
            for b in ("bbox_left", "bbox_right", "bbox_upper", "bbox_lower"):
                self.assertIs(feats[b], True)
        self.assertEqual([(s["name"], s["params"]) for s in d["skills"]], [("Pick", ["robot", "item"]), ("PutIn", ["robot", "item", "jar"])])
        self.assertEqual(d["goal_predicates"], [{"name": "Stored", "params": ["item"]}])
        self.assertEqual(pddl_predicates(d["initial_model"]), {"HandEmpty": 1, "Holding": 2, "InJar": 2, "Stored": 1})
        self.assertIn("(:requirements :strips :typing)", d["initial_model"])
        self.assertEqual(d["initial_model"].count("("), d["initial_model"].count(")"))
        self.assertTrue(d["perceive"])
        self.assertEqual(d["max_skill_calls"], 30)
        self.assertEqual(d["num_tasks"], {"train": 10, "test": 50})
        json.dumps(d, allow_nan=False)

    def test_settings(self):
        for bad, field in (
            ({"colour": "red"}, "settings.colour"),
            ({"num_items": "many"}, "settings.num_items"),
            ({"num_items": "0"}, "settings.num_items"),
            ({"num_items": "7"}, "settings.num_items"),
            ({"num_jars": "2"}, "settings.num_jars"),
            ({"num_items": "4", "num_jars": "3"}, "settings.num_jars"),
            ({"num_jars": "11"}, "settings.num_jars"),
        ):
            with self.subTest(settings=bad), self.assertRaises(ProtocolError) as cm:
                self.w.describe(bad)
            self.assertEqual((cm.exception.code, cm.exception.field), (-32602, field))
        d = self.w.describe({"num_items": "3", "num_jars": "5"})
        self.assertEqual({s["key"]: s["value"] for s in d["settings"]}, {"num_items": "3", "num_jars": "5"})
        for split in ("train", "test"):
            for t in self.w.tasks(split, 10, 2):
                self.assertEqual(len(t["goal"]), 3)
                self.assertEqual(sum(o["type"] == "jar" for o in t["objects"]), 5)
        d = self.w.describe({})
        self.assertEqual({s["key"]: s["value"] for s in d["settings"]}, {"num_items": "auto", "num_jars": "auto"})

    # -- tasks --------------------------------------------------------------------------------

    def test_determinism_and_prefix(self):
        for split in ("train", "test"):
            a = self.w.tasks(split, 12, 5)
            self.assertEqual(a, self.w.tasks(split, 12, 5))
            self.assertEqual(a, JarsWorld().tasks(split, 12, 5))
            for k in (0, 1, 4, 11):
                self.assertEqual(self.w.tasks(split, k, 5), a[:k])
            self.assertNotEqual(a, self.w.tasks(split, 12, 6))
        self.assertNotEqual(self.w.tasks("train", 5, 0), self.w.tasks("test", 5, 0))
        # Train seed 10000 is not test seed 0 either.
        self.assertNotEqual(self.w.tasks("train", 5, 10000), self.w.tasks("test", 5, 0))

    def test_counts_and_solvability(self):
        counts = {"train": set(), "test": set()}
        for split in ("train", "test"):
            for seed in range(4):
                for t in self.w.tasks(split, 15, seed):
                    goal_items = [a["args"][0] for a in t["goal"]]
                    self.assertTrue(all(a["predicate"] == "Stored" for a in t["goal"]))
                    counts[split].add(len(goal_items))
                    names = [o["name"] for o in t["objects"]]
                    self.assertEqual(names[0], "robot")
                    jars = [o["name"] for o in t["objects"] if o["type"] == "jar"]
                    self.assertEqual(len(jars), len(goal_items) + 2)
                    roles = self.roles(t["state"]["handle"])
                    self.assertEqual(sorted(roles.values()).count("closed"), 1)
                    self.assertEqual(sorted(roles.values()).count("full"), 1)
                    self.assertGreaterEqual(sorted(roles.values()).count("open"), len(goal_items))
                    self.assertTrue(t["solvable"])
                    s = self.truth(t["state"]["handle"])
                    for i in goal_items:
                        item = next(x for x in s["items"] if x["name"] == i)
                        self.assertIsNone(item["in"])
                    self.assertFalse(self.w.goal_holds(t["state"]["handle"], t["goal"]))
        self.assertEqual(counts, {"train": {1, 2}, "test": {2, 3}})

    def test_every_task_is_solved_by_the_obvious_plan(self):
        for split in ("train", "test"):
            for t in self.w.tasks(split, 10, 9):
                h = t["state"]["handle"]
                roles = self.roles(h)
                open_jars = [j for j, r in sorted(roles.items()) if r == "open"]
                for a, jar in zip(t["goal"], open_jars):
                    h = self.ok(h, "Pick", "robot", a["args"][0])
                    h = self.ok(h, "PutIn", "robot", a["args"][0], jar)
                self.assertTrue(self.w.goal_holds(h, t["goal"]))

    def test_features(self):
        t = self.first_task()
        f = t["state"]["features"]
        self.assertEqual(f["robot"]["hand_empty"], 1.0)
        for o in t["objects"]:
            self.assertIn(o["name"], f)
            for b in ("bbox_left", "bbox_right", "bbox_upper", "bbox_lower"):
                self.assertEqual(f[o["name"]][b], 0.0)
        h = self.ok(t["state"]["handle"], "Pick", "robot", "item0")
        r = self.w.execute(t["state"]["handle"], "Pick", ["robot", "item0"])
        f2 = r["state"]["features"]
        self.assertEqual(f2["robot"]["hand_empty"], 0.0)
        self.assertEqual(f2["item0"]["held"], 1.0)
        self.assertEqual(f2["item0"]["x"], f2["robot"]["x"])
        self.assertEqual(self.truth(h)["robot"]["holding"], "item0")

    # -- skills -------------------------------------------------------------------------------

    def test_failure_reasons(self):
        t = self.first_task(num_items=2, num_jars=4)
        h0 = t["state"]["handle"]
        roles = self.roles(h0)
        closed = next(j for j, r in roles.items() if r == "closed")
        full = next(j for j, r in roles.items() if r == "full")
        opens = sorted(j for j, r in roles.items() if r == "open")
        s = self.truth(h0)
        distractor = next(i["name"] for i in s["items"] if i["in"])
        self.assertEqual(self.fails(h0, "PutIn", "robot", "item0", opens[0]), "the robot is not holding the item")
        self.assertEqual(self.fails(h0, "Pick", "robot", distractor), "the item is inside a jar")
        h1 = self.ok(h0, "Pick", "robot", "item0")
        self.assertEqual(self.fails(h1, "Pick", "robot", "item1"), "the hand is not empty")
        self.assertEqual(self.fails(h1, "PutIn", "robot", "item1", opens[0]), "the robot is not holding the item")
        self.assertEqual(self.fails(h1, "PutIn", "robot", "item0", closed), "the jar's lid is closed")
        self.assertEqual(self.fails(h1, "PutIn", "robot", "item0", full), "the jar is full")
        h2 = self.ok(h1, "PutIn", "robot", "item0", opens[0])
        self.assertEqual(self.fails(h2, "Pick", "robot", "item0"), "the item is inside a jar")
        h3 = self.ok(h2, "Pick", "robot", "item1")
        self.assertEqual(self.fails(h3, "PutIn", "robot", "item1", opens[0]), "the jar is full")
        h4 = self.ok(h3, "PutIn", "robot", "item1", opens[1])
        self.assertTrue(self.w.goal_holds(h4, t["goal"]))
        # Old handles still mean their states.
        self.assertEqual(self.fails(h0, "PutIn", "robot", "item0", opens[0]), "the robot is not holding the item")
        self.assertEqual(self.ok(h0, "Pick", "robot", "item0"), h1)

    def test_bad_arguments(self):
        h = self.first_task()["state"]["handle"]
        for name, args, field in (
            ("Pick", ["robot", "nobody"], "skill.args[1]"),
            ("Pick", ["robot", "jar0"], "skill.args[1]"),
            ("Pick", ["item0", "item0"], "skill.args[0]"),
            ("Pick", ["robot"], "skill.args"),
            ("Fly", ["robot"], "skill.name"),
        ):
            with self.subTest(name=name, args=args), self.assertRaises(ProtocolError) as cm:
                self.w.execute(h, name, args)
            self.assertEqual((cm.exception.code, cm.exception.field), (-32602, field))
        self.assertTrue(self.w.execute(h, "pick", ["ROBOT", "Item0"])["success"])

    def test_bad_handles(self):
        good = json.loads(self.first_task()["state"]["handle"])
        broken = [
            "nonsense",
            "[]",
            json.dumps(dict(good, extra=1)),
            json.dumps(dict(good, robot=dict(good["robot"], holding="ghost"))),
            json.dumps(dict(good, items=[dict(good["items"][0], **{"in": "ghost"})])),
            json.dumps(dict(good, items=[dict(good["items"][0], colour="mauve")])),
        ]
        for h in broken:
            for call in (
                lambda: self.w.execute(h, "Pick", ["robot", "item0"]),
                lambda: self.w.render(h),
                lambda: self.w.goal_holds(h, []),
                lambda: self.w.classify_given(h, []),
                lambda: self.w.perceive(h, []),
            ):
                with self.subTest(handle=h), self.assertRaises(ProtocolError) as cm:
                    call()
                self.assertEqual((cm.exception.code, cm.exception.field), (-32000, "state"))

    # -- given predicates and goals -----------------------------------------------------------

    def test_classify_given(self):
        t = self.first_task(num_items=1, num_jars=3)
        h0 = t["state"]["handle"]
        s = self.truth(h0)
        d_item = next(i for i in s["items"] if i["in"])
        preds = ["HandEmpty", "Holding", "InJar", "Stored"]
        atoms = self.w.classify_given(h0, preds)
        self.assertEqual(
            atoms,
            [
                {"predicate": "HandEmpty", "args": ["robot"]},
                {"predicate": "InJar", "args": [d_item["name"], d_item["in"]]},
                {"predicate": "Stored", "args": [d_item["name"]]},
            ],
        )
        h1 = self.ok(h0, "Pick", "robot", "item0")
        self.assertEqual(self.w.classify_given(h1, ["Holding", "HandEmpty"]), [{"predicate": "Holding", "args": ["robot", "item0"]}])
        self.assertEqual(self.w.classify_given(h1, []), [])
        with self.assertRaises(ProtocolError) as cm:
            self.w.classify_given(h1, ["Stored", "Open"])
        self.assertEqual(cm.exception.field, "predicates[1]")

    def test_goal_holds_checks_atoms(self):
        h = self.first_task()["state"]["handle"]
        self.assertTrue(self.w.goal_holds(h, []))
        self.assertTrue(self.w.goal_holds(h, [{"predicate": "HandEmpty", "args": ["robot"]}]))
        for goal, field in (
            ([{"predicate": "Open", "args": ["jar0"]}], "goal[0].predicate"),
            ([{"predicate": "Stored", "args": ["jar0"]}], "goal[0].args[0]"),
            ([{"predicate": "Stored", "args": []}], "goal[0].args"),
        ):
            with self.subTest(goal=goal), self.assertRaises(ProtocolError) as cm:
                self.w.goal_holds(h, goal)
            self.assertEqual(cm.exception.field, field)

    # -- perceive -----------------------------------------------------------------------------

    def test_perceive(self):
        t = self.first_task(num_items=1, num_jars=3)
        h0 = t["state"]["handle"]
        s = self.truth(h0)
        roles = self.roles(h0)
        closed = next(j for j, r in roles.items() if r == "closed")
        full = next(j for j, r in roles.items() if r == "full")
        open_ = next(j for j, r in roles.items() if r == "open")
        d_item = next(i for i in s["items"] if i["in"])
        item0 = s["items"][0]
        h1 = self.ok(h0, "Pick", "robot", "item0")
        qs = [
            q_rel("inside", d_item["name"], full),
            q_rel("inside", d_item["name"], open_),
            q_rel("inside", "item0", full),
            q_prop("open", closed),
            q_prop("closed", closed),
            q_prop("open", open_),
            q_prop("empty", open_),
            q_prop("filled", full),
            q_prop("empty", full),
            q_prop("on_table", "item0"),
            q_prop("on_table", d_item["name"]),
            q_prop("colour", "item0", item0["colour"]),
            q_prop("colour", "item0", "black"),
            q_prop("colour", "robot", "grey"),
            q_prop("colour", closed, "white"),
            q_rel("holding", "robot", "item0"),
        ]
        self.assertEqual(
            self.w.perceive(h0, qs),
            [True, False, False, False, True, True, True, True, False, True, False, True, False, True, True, False],
        )
        self.assertEqual(self.w.perceive(h1, [q_rel("holding", "robot", "item0"), q_prop("on_table", "item0")]), [True, False])
        # left_of / right_of by x.
        xs = {j["name"]: j["x"] for j in s["jars"]}
        a, b = sorted(xs, key=xs.get)[:2]
        self.assertEqual(self.w.perceive(h0, [q_rel("left_of", a, b), q_rel("right_of", a, b), q_rel("right_of", b, a), q_rel("left_of", a, a)]), [True, False, True, False])
        # An item in a jar stands where the jar stands: neither left nor right of it.
        self.assertEqual(self.w.perceive(h0, [q_rel("left_of", d_item["name"], full), q_rel("right_of", d_item["name"], full)]), [False, False])
        # Everything else cannot be judged.
        others = [q_rel("on_top", "item0", open_), q_rel("covers", "robot", "item0"), q_rel("inside", open_, "item0"),
                  q_rel("holding", "item0", "robot"), q_prop("open", "item0"), q_prop("turned_on", "robot"),
                  q_prop("on_table", open_), q_prop("colour", "item0", "mauve"), q_prop("sparkly", "item0"),
                  {"relation": "hugging", "args": ["robot", "item0"]}]
        for ans in self.w.perceive(h0, others):
            self.assertIsInstance(ans, dict)
            self.assertIsInstance(ans["error"], str)
        with self.assertRaises(ProtocolError) as cm:
            self.w.perceive(h0, [q_prop("open", closed), q_rel("inside", "item0", "ghost")])
        self.assertEqual(cm.exception.field, "questions[1].args[1]")
        with self.assertRaises(ProtocolError) as cm:
            self.w.perceive(h0, [{"relation": "inside", "args": ["item0"]}])
        self.assertEqual(cm.exception.field, "questions[0].args")

    # -- render -------------------------------------------------------------------------------

    def test_render(self):
        t = self.first_task(num_items=2, num_jars=4)
        h0 = t["state"]["handle"]
        names = [o["name"] for o in t["objects"]]
        roles = self.roles(h0)
        closed = next(j for j, r in roles.items() if r == "closed")
        h1 = self.ok(h0, "Pick", "robot", "item0")
        for h in (h0, h1):
            r = self.w.render(h)
            self.assertEqual((r["width"], r["height"]), (320, 200))
            img = read_png(unb64(r["image"]))
            mask = read_png(unb64(r["mask"]))
            self.assertEqual((img.width, img.height, img.color_type, img.bit_depth), (320, 200, 2, 8))
            self.assertEqual((mask.width, mask.height, mask.color_type, mask.bit_depth), (320, 200, 0, 8))
            vals = mask.values()
            self.assertLessEqual(max(vals), len(names))
            counts = [vals.count(i + 1) for i in range(len(names))]
            for n, c in zip(names, counts):
                self.assertGreater(c, 0, "%s is not in view" % n)
                self.assertEqual(r["coverage"][n]["visible"], c)
                self.assertGreaterEqual(r["coverage"][n]["unoccluded"], c)
            rgb = img.rgb()

            def box(name):
                v = names.index(name) + 1
                pts = [(i % 320, i // 320) for i, m in enumerate(vals) if m == v]
                return min(p[0] for p in pts), min(p[1] for p in pts), max(p[0] for p in pts), max(p[1] for p in pts)

            # The closed jar's lid: dark pixels at the top of its mask.
            x0, y0, x1, y1 = box(closed)
            i = (y0 * 320 + (x0 + x1) // 2) * 3
            self.assertEqual(nearest_colour(rgb[i : i + 3]), "black")
            for j, role in roles.items():
                if role != "closed":
                    jx0, jy0, _, _ = box(j)
                    self.assertGreater(jy0, y0, "an open jar has no lid above its body")
            # Items: their drawn colour names their colour.
            s = self.truth(h)
            for item in s["items"]:
                ix0, iy0, ix1, iy1 = box(item["name"])
                self.assertEqual((ix1 - ix0 + 1, iy1 - iy0 + 1), (12, 12))
                i = (((iy0 + iy1) // 2) * 320 + (ix0 + ix1) // 2) * 3
                self.assertEqual(nearest_colour(rgb[i : i + 3]), item["colour"])
                if item["in"]:
                    jx0, jy0, jx1, jy1 = box(item["in"])
                    self.assertTrue(jx0 < ix0 and ix1 < jx1 and jy0 < iy0 and iy1 < jy1, "drawn inside its jar")
                elif s["robot"]["holding"] == item["name"]:
                    rx0, ry0, rx1, ry1 = box("robot")
                    self.assertTrue(rx0 < ix0 and ix1 < rx1 and iy0 < ry1, "drawn in the gripper")
                else:
                    self.assertEqual(iy1, 149, "standing on the table")
        self.assertEqual(self.w.render(h0), self.w.render(h0))


if __name__ == "__main__":
    unittest.main()
