"""Broken: render never answers."""

import time

from _common import JarsWorld, serve


class Hang(JarsWorld):
    def render(self, state):
        time.sleep(3600)
        return {}


serve(Hang)
