"""Broken: prints a progress line on stdout before every execute response."""

import sys

from _common import Dispatcher, JarsWorld, raw_loop


def before(method):
    if method == "execute":
        sys.stdout.write("moving the arm...\n")


raw_loop(Dispatcher(JarsWorld()), before=before)
