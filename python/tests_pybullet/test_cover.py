"""PyBullet Cover (vispred_pybullet.cover): every skill once, the physics' failures, the
camera and its mask, determinism from handles, and the conformance checker.

Needs pybullet (scripts/setup-pybullet.sh): run with that environment's python,
``python -m unittest discover -s tests_pybullet`` from ``python/``.
"""

import base64
import os
import subprocess
import sys
import unittest

from vispred_env.images import read_png
from vispred_pybullet.cover import CoverWorld, World

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def covers(b, t):
    return [{"predicate": "Covers", "args": [b, t]}]


class CoverSkills(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.w = CoverWorld()
        cls.w.describe({})
        cls.task = cls.w.tasks("train", 1, 1)[0]
        cls.init = cls.task["state"]["handle"]

    def pick(self, handle, block):
        return self.w.execute(handle, "Pick", [block])

    def test_pick_then_place_covers_the_target(self):
        held = self.pick(self.init, "block0")
        self.assertTrue(held["success"], held)
        f = held["state"]["features"]
        self.assertEqual(f["robby"]["fingers"], 0.0, "the fingers closed on the block")
        self.assertNotEqual(f["block0"]["grasp"], -1.0)
        self.assertAlmostEqual(f["block0"]["pose_y_norm"], f["robby"]["pose_y_norm"], delta=0.01)
        self.assertEqual(World.load(held["state"]["handle"]).held, 0)
        placed = self.w.execute(held["state"]["handle"], "Place", ["block0", "target0"])
        self.assertTrue(placed["success"], placed)
        h = placed["state"]["handle"]
        self.assertTrue(self.w.goal_holds(h, covers("block0", "target0")))
        self.assertFalse(self.w.goal_holds(h, covers("block0", "target1")))
        self.assertEqual(self.w.classify_given(h, ["Covers"]), covers("block0", "target0"))
        self.assertEqual(placed["state"]["features"]["robby"]["fingers"], 1.0)
        self.assertEqual(self.w.perceive(h, [{"relation": "covers", "args": ["block0", "target0"]}]), [True])

    def test_place_ignores_its_block_argument_as_in_the_paper(self):
        held = self.pick(self.init, "block1")
        placed = self.w.execute(held["state"]["handle"], "Place", ["block0", "target0"])
        self.assertTrue(placed["success"], placed)
        self.assertTrue(self.w.goal_holds(placed["state"]["handle"], covers("block1", "target0")))

    def test_the_physics_refuses_what_the_paper_says_fails(self):
        held = self.pick(self.init, "block0")["state"]["handle"]
        again = self.pick(held, "block1")
        self.assertFalse(again["success"])
        self.assertIn("struck", again["reason"])
        self.assertFalse(self.pick(held, "block0")["success"], "the block is already in the hand")
        empty = self.w.execute(self.init, "Place", ["block0", "target0"])
        self.assertFalse(empty["success"])
        covered = self.w.execute(held, "Place", ["block0", "target0"])["state"]["handle"]
        other = self.pick(covered, "block1")["state"]["handle"]
        onto = self.w.execute(other, "Place", ["block1", "target0"])
        self.assertFalse(onto["success"], "the target is covered: the lowered block strikes block0")
        self.assertIn("block0", onto["reason"])

    def test_a_handle_gives_the_same_outcome_whatever_ran_before(self):
        first = self.pick(self.init, "block0")
        for t in self.w.tasks("test", 3, 7):
            self.pick(t["state"]["handle"], "block2")
        self.assertEqual(self.pick(self.init, "block0"), first)
        fresh = CoverWorld()
        fresh.describe({})
        self.assertEqual(fresh.execute(self.init, "Pick", ["block0"]), first)

    def test_only_the_objects_and_predicates_asked_for_are_answered(self):
        placed = self.w.execute(self.pick(self.init, "block0")["state"]["handle"], "Place", ["block0", "target0"])
        h = placed["state"]["handle"]
        self.assertEqual(self.w.classify_given(h, []), [])
        from vispred_env.protocol import ProtocolError

        with self.assertRaises(ProtocolError):
            self.w.perceive(h, [{"relation": "covers", "args": ["block00", "target0"]}])

    def test_the_camera_sees_every_object_and_the_mask_names_them(self):
        out = self.w.render(self.init)
        img = read_png(base64.b64decode(out["image"]))
        mask = read_png(base64.b64decode(out["mask"]))
        self.assertEqual((img.width, img.height), (out["width"], out["height"]))
        seen = set(mask.values())
        names = [o["name"] for o in self.task["objects"]]
        for i, name in enumerate(names):
            self.assertIn(i + 1, seen, "%s is not in the mask" % name)

    def test_tasks_follow_the_papers_distribution(self):
        train = self.w.tasks("train", 6, 3)
        test = self.w.tasks("test", 6, 3)
        self.assertEqual(self.w.tasks("train", 2, 3), train[:2], "the first k of n are the tasks of n = k")
        for t in train:
            self.assertEqual(sum(o["type"] == "block" for o in t["objects"]), 2)
        for t in test:
            self.assertEqual(sum(o["type"] == "block" for o in t["objects"]), 3)
        self.assertEqual([len(t["goal"]) for t in test], [1, 1, 2, 1, 1, 2])
        for t in train + test:
            self.assertEqual(self.w.classify_given(t["state"]["handle"], ["Covers"]), [], "targets start uncovered")


class Conformance(unittest.TestCase):
    def test_the_checker_passes(self):
        cmd = "%s -m vispred_pybullet.cover" % sys.executable
        env = dict(os.environ, PYTHONPATH=ROOT)
        out = subprocess.run(
            [sys.executable, "-m", "vispred_env.check", cmd], cwd=ROOT, env=env, capture_output=True, text=True
        )
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)
        self.assertIn("conforms", out.stdout + out.stderr)


if __name__ == "__main__":
    unittest.main()
