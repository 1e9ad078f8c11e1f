"""Broken: describe has no name (required) and no summary (vispred takes an empty one: a
warning)."""

from _common import JarsWorld, serve


class Nameless(JarsWorld):
    def describe(self, settings):
        d = super().describe(settings)
        del d["name"]
        del d["summary"]
        return d


serve(Nameless)
