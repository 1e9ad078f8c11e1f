"""The checker: it passes the example world and an environment written without the SDK, and
reports the expected FAIL lines for deliberately broken environments."""

import contextlib
import io
import os
import re
import subprocess
import tempfile
import unittest
from concurrent.futures import ThreadPoolExecutor

import support
from vispred_env.check import Problem, check, main

# Each broken environment and the FAIL lines (exact) the checker must print for it; other
# FAIL lines are not allowed either, so that the checker stays precise.
BROKEN = {
    "junk_stdout": [
        'FAIL execute: (response): the response line is not JSON (stdout must carry responses only) (got "moving the arm...")',
    ],
    "wrong_id": [
        "FAIL tasks: id: the response's id is not the request's (2) (got 3)",
    ],
    "missing_field": [
        "FAIL describe: name: missing or not a non-empty string (got null)",
    ],
    "nondeterministic": [
        "FAIL tasks: tasks: not deterministic: the same call (split train, n 4, seed 0) gave different tasks",
        "FAIL tasks: tasks: the 2 tasks of n = 2 are not the first 2 of n = 4 (split train, n 4, seed 0)",
        "FAIL tasks: tasks: not deterministic: a restarted child gives other tasks (split test, seed 0)",
    ],
    "bad_mask": [
        "FAIL render: mask: a value is more than the task's 6 objects (got 46)",
    ],
    "hang": [
        "FAIL render: (response): no response within 1 s",
    ],
    "no_exit": [
        "FAIL (exit): stdin: the child did not exit within 2 s of end of file on stdin",
    ],
    "bad_tasks": [
        "FAIL tasks: tasks[0].state.features.robot: visible features missing: hand_empty",
        'FAIL tasks: tasks[0].goal[0].predicate: not one of the goal predicates (got "Stowed")',
        "FAIL execute: state.features.robot: visible features missing: hand_empty",
        "FAIL execute: state.features.ghost: not an object of the task",
    ],
    "crash": [
        "FAIL execute: (response): the child exited instead of answering"
        " (exit status 3; last stderr line: segmentation fault in the simulator)",
    ],
    "wrong_errors": [
        "FAIL execute: error.code: a garbage handle: expected error -32000 (got -32002)",
        'FAIL execute: error.data.field: an unknown skill: expected data.field skill.name (got "skill")',
        "FAIL render: error.code: a garbage handle: expected error -32000 (got -32002)",
        "FAIL goal_holds: error.code: a garbage handle: expected error -32000 (got -32002)",
        "FAIL classify_given: error.code: a garbage handle: expected error -32000 (got -32002)",
        "FAIL perceive: error.code: a garbage handle: expected error -32000 (got -32002)",
        "FAIL describe: (error): protocol 99: expected error -32001, got a result",
    ],
}

_pool = ThreadPoolExecutor(max_workers=4)
_runs = {}


def _run(name, cmd, timeout=10.0):
    """Start (once) a checker run in the background; the tests wait for their own."""
    if name not in _runs:
        _runs[name] = _pool.submit(check, cmd, timeout)
    return _runs[name]


def setUpModule():
    # The runs are independent: start them all at once (the checker mostly waits).
    _run("jars", support.JARS_CMD)
    _run("raw", support.RAW_CMD)
    _run("stray", [support.PY, os.path.join(support.TESTS, "stray_print_env.py")])
    for name in BROKEN:
        _run(name, support.broken(name), timeout=1.0)


def tearDownModule():
    _pool.shutdown(wait=True)


def fails(problems):
    return [str(p) for p in problems if not p.warning]


class Conforming(unittest.TestCase):
    def test_example_world(self):
        problems = _run("jars", support.JARS_CMD).result()
        self.assertEqual([str(p) for p in problems], [])

    def test_environment_written_from_the_document_alone(self):
        with open(support.RAW_CMD[1]) as f:
            src = f.read()
        self.assertNotIn("vispred_env", src.split('"""', 2)[2])  # the code does not use the SDK
        problems = _run("raw", support.RAW_CMD).result()
        self.assertEqual([str(p) for p in problems], [])

    def test_readme_example(self):
        with open(os.path.join(support.PYDIR, "README.md")) as f:
            text = f.read()
        code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "lamp.py")
            with open(path, "w") as f:
                f.write(code)
            problems = check([support.PY, path], timeout=10)
        self.assertEqual(fails(problems), [])

    def test_stray_prints_are_guarded(self):
        problems = _run("stray", [support.PY, os.path.join(support.TESTS, "stray_print_env.py")]).result()
        self.assertEqual(fails(problems), [])


class Broken(unittest.TestCase):
    def test_broken_environments(self):
        for name, expected in BROKEN.items():
            with self.subTest(env=name):
                problems = _run(name, support.broken(name), timeout=1.0).result()
                self.assertEqual(fails(problems), expected)
                if name == "missing_field":
                    self.assertIn("WARN describe: summary: missing (vispred takes an empty one)", [str(p) for p in problems])
                for p in problems:
                    self.assertIsInstance(p, Problem)


class CommandLine(unittest.TestCase):
    def run_cli(self, *args):
        return subprocess.run(
            [support.PY, "-m", "vispred_env.check"] + list(args),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            timeout=60,
            cwd=support.PYDIR,
        )

    def test_one_word_command_passes(self):
        p = self.run_cli('%s "%s"' % (support.PY, support.RAW_CMD[1]))
        out = p.stdout.decode()
        self.assertEqual(p.returncode, 0, out + p.stderr.decode())
        self.assertIn("conforms to protocol 1", out)
        self.assertNotIn("RuntimeWarning", p.stderr.decode())

    def test_words_after_double_dash_fail(self):
        p = self.run_cli("--timeout", "5", "--", support.PY, os.path.join(support.BROKEN, "missing_field.py"))
        out = p.stdout.decode().splitlines()
        self.assertEqual(p.returncode, 1)
        self.assertEqual(out[:2], [
            "FAIL describe: name: missing or not a non-empty string (got null)",
            "WARN describe: summary: missing (vispred takes an empty one)",
        ])
        self.assertRegex(out[-1], r"1 problem in \d+ calls; 1 warning$")

    def test_settings_are_sent(self):
        p = self.run_cli("--set", "num_items=9", "--", *support.JARS_CMD)
        self.assertEqual(p.returncode, 1)
        self.assertIn('FAIL describe: error: unexpected error -32602 (got "setting num_items: 9 is outside [1, 6]")', p.stdout.decode())

    def test_usage(self):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            self.assertEqual(main([]), 2)
            self.assertEqual(main(["--timeout"]), 2)
            self.assertEqual(main(["--bogus", "x"]), 2)
            self.assertEqual(main(["--help"]), 0)
        self.assertIn("--timeout needs a value", err.getvalue())
        self.assertIn("unknown option --bogus", err.getvalue())

    def test_command_that_cannot_start(self):
        problems = check(["/nonexistent/vispred-env-command"], timeout=5)
        self.assertEqual(len(fails(problems)), 1)
        self.assertTrue(fails(problems)[0].startswith("FAIL (start): command: cannot start the command"))


if __name__ == "__main__":
    unittest.main()
