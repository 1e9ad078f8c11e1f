"""Broken: goals use an undeclared predicate, the robot lacks a visible feature, and a skill's
state names an object the task does not have."""

from _common import JarsWorld, serve


class BadTasks(JarsWorld):
    def _task(self, rng, split):
        t = super()._task(rng, split)
        t["goal"][0]["predicate"] = "Stowed"
        return t

    def _state(self, s):
        st = super()._state(s)
        del st["features"]["robot"]["hand_empty"]
        if s["robot"]["holding"] is not None:
            st["features"]["ghost"] = {"x": 0.0}
        return st


serve(BadTasks)
