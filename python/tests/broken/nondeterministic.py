"""Broken: tasks drawn from an unseeded generator."""

import random

from _common import JarsWorld, serve


class Nondeterministic(JarsWorld):
    def tasks(self, split, n, seed):
        rng = random.Random()  # seeded from the OS: differs per call
        return [self._task(rng, split) for _ in range(n)]


serve(Nondeterministic)
