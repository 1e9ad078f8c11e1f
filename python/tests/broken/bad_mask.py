"""Broken: the render's mask has values past the task's objects."""

import base64

from _common import JarsWorld, serve
from vispred_env.images import png_gray8, read_png


class BadMask(JarsWorld):
    def render(self, state):
        r = super().render(state)
        png = read_png(base64.b64decode(r["mask"]))
        vals = [v + 40 if v else 0 for v in png.values()]
        r["mask"] = base64.b64encode(png_gray8(png.width, png.height, vals)).decode()
        return r


serve(BadMask)
