"""Broken: the process dies on every PutIn."""

import os
import sys

from _common import JarsWorld, serve


class Crash(JarsWorld):
    def execute(self, state, skill_name, args):
        if skill_name == "PutIn":
            sys.stderr.write("segmentation fault in the simulator\n")
            sys.stderr.flush()
            os._exit(3)
        return super().execute(state, skill_name, args)


serve(Crash)
