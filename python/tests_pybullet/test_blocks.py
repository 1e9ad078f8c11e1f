"""PyBullet Blocks (vispred_pybullet.blocks): every skill once, the physics' failures (a block
under another cannot be picked, nothing stacks on a covered block), the sampler of
PutOnTable, the camera, determinism from handles, and the conformance checker.

Needs pybullet (scripts/setup-pybullet.sh); see test_cover.py for how to run it.
"""

import base64
import os
import subprocess
import sys
import unittest

from vispred_env.images import read_png
from vispred_pybullet.blocks import PILE_GAP, BlocksWorld, World

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def a_pile_of_three(w):
    """The first training task (of some seed) with a pile of at least three blocks: the
    task, its world, and the pile from the bottom."""
    for seed in range(1, 40):
        for t in w.tasks("train", 6, seed):
            world = World.load(t["state"]["handle"])
            for bottom in range(len(world.blocks)):
                if not world.on_table(bottom):
                    continue
                pile = [bottom]
                while True:
                    up = [b for b in range(len(world.blocks)) if world.on(b, pile[-1])]
                    if not up:
                        break
                    pile.append(up[0])
                if len(pile) >= 3:
                    return t, world, pile
    raise AssertionError("no pile of three in the first tasks")


class BlocksSkills(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.w = BlocksWorld()
        cls.w.describe({})
        cls.task, cls.world, cls.pile = a_pile_of_three(cls.w)
        cls.init = cls.task["state"]["handle"]

    def run_skill(self, handle, name, *args):
        return self.w.execute(handle, name, ["robby"] + ["block%d" % a for a in args])

    def test_unstack_put_down_and_stack_again(self):
        bottom, middle, top = self.pile[0], self.pile[1], self.pile[-1]
        picked = self.run_skill(self.init, "Pick", top)
        self.assertTrue(picked["success"], picked)
        f = picked["state"]["features"]
        self.assertEqual(f["robby"]["fingers"], 0.0)
        self.assertEqual(World.load(picked["state"]["handle"]).held, top)
        down = self.run_skill(picked["state"]["handle"], "PutOnTable")
        self.assertTrue(down["success"], down)
        after = World.load(down["state"]["handle"])
        self.assertTrue(after.on_table(top))
        others = [b for b in range(len(after.blocks)) if b != top]
        self.assertTrue(all(abs(after.blocks[top][1] - after.blocks[b][1]) > PILE_GAP - 0.01 for b in others))
        regrab = self.run_skill(down["state"]["handle"], "Pick", top)
        if len(self.pile) == 3:
            onto = self.run_skill(regrab["state"]["handle"], "Stack", middle)
            self.assertTrue(onto["success"], onto)
            self.assertTrue(World.load(onto["state"]["handle"]).on(top, middle))
        self.assertTrue(self.w.goal_holds(down["state"]["handle"], [{"predicate": "OnTable", "args": ["block%d" % top]}]))
        self.assertIn({"predicate": "OnTable", "args": ["block%d" % bottom]}, self.w.classify_given(self.init, ["OnTable"]))

    def test_the_physics_refuses_what_the_paper_says_fails(self):
        bottom, top = self.pile[0], self.pile[-1]
        under = self.run_skill(self.init, "Pick", bottom)
        self.assertFalse(under["success"], "a block under another cannot be picked")
        self.assertIn("struck", under["reason"])
        self.assertFalse(self.run_skill(self.init, "Stack", top)["success"], "nothing in the hand")
        self.assertFalse(self.run_skill(self.init, "PutOnTable")["success"], "nothing in the hand")
        held = self.run_skill(self.init, "Pick", top)["state"]["handle"]
        self.assertFalse(self.run_skill(held, "Pick", top)["success"], "the block is already in the hand")
        self.assertFalse(self.run_skill(held, "Stack", top)["success"], "not on itself")
        covered = self.run_skill(held, "Stack", bottom)
        self.assertFalse(covered["success"], "the bottom block is covered")
        self.assertIn("struck", covered["reason"])

    def test_a_handle_gives_the_same_outcome_whatever_ran_before(self):
        top = self.pile[-1]
        first = self.run_skill(self.init, "Pick", top)
        down = self.run_skill(first["state"]["handle"], "PutOnTable")
        for t in self.w.tasks("test", 2, 5):
            self.w.render(t["state"]["handle"])
        self.assertEqual(self.run_skill(self.init, "Pick", top), first)
        fresh = BlocksWorld()
        fresh.describe({})
        self.assertEqual(fresh.execute(first["state"]["handle"], "PutOnTable", ["robby"]), down)

    def test_the_camera_sees_every_block_and_the_perception_answers_the_truth(self):
        out = self.w.render(self.init)
        seen = set(read_png(base64.b64decode(out["mask"])).values())
        for i in range(len(self.task["objects"])):
            self.assertIn(i + 1, seen, "%s is not in the mask" % self.task["objects"][i]["name"])
        a, b = self.pile[1], self.pile[0]
        q = [
            {"relation": "directly_on_top", "args": ["block%d" % a, "block%d" % b]},
            {"relation": "directly_on_top", "args": ["block%d" % b, "block%d" % a]},
            {"property": "clear", "args": ["block%d" % self.pile[-1]]},
            {"relation": "holding", "args": ["robby", "block%d" % a]},
        ]
        self.assertEqual(self.w.perceive(self.init, q), [True, False, True, False])

    def test_tasks_follow_the_papers_distribution(self):
        train, test = self.w.tasks("train", 8, 2), self.w.tasks("test", 8, 2)
        self.assertEqual(self.w.tasks("train", 3, 2), train[:3])
        for split, tasks, sizes in (("train", train, (3, 4)), ("test", test, (5, 6))):
            for t in tasks:
                n = sum(o["type"] == "block" for o in t["objects"])
                self.assertIn(n, sizes, split)
                self.assertFalse(self.w.goal_holds(t["state"]["handle"], t["goal"]), "the goal is another arrangement")
                self.assertEqual(sum(a["predicate"] == "OnTable" for a in t["goal"]) + sum(
                    a["predicate"] == "On" for a in t["goal"]), n, "every block is in the goal once")


class Conformance(unittest.TestCase):
    def test_the_checker_passes(self):
        cmd = "%s -m vispred_pybullet.blocks" % sys.executable
        env = dict(os.environ, PYTHONPATH=ROOT)
        out = subprocess.run(
            [sys.executable, "-m", "vispred_env.check", cmd], cwd=ROOT, env=env, capture_output=True, text=True
        )
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)


if __name__ == "__main__":
    unittest.main()
