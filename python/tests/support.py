"""Test support: puts the package on sys.path (and on PYTHONPATH for child processes), so
the tests run without installing it."""

import os
import sys

TESTS = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.dirname(TESTS)
BROKEN = os.path.join(TESTS, "broken")
PY = sys.executable

if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)
_pp = os.environ.get("PYTHONPATH", "")
if PYDIR not in _pp.split(os.pathsep):
    os.environ["PYTHONPATH"] = PYDIR + (os.pathsep + _pp if _pp else "")

JARS_CMD = [PY, "-m", "vispred_env.examples.jars"]
RAW_CMD = [PY, os.path.join(TESTS, "raw_env.py")]


def broken(name):
    """The command of a broken environment in tests/broken/."""
    return [PY, os.path.join(BROKEN, name + ".py")]
