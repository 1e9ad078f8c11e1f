"""Shared by the deliberately broken environments: puts the package on sys.path and offers
the jars world to break."""

import os
import sys

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")))

from vispred_env.examples.jars import JarsWorld  # noqa: E402
from vispred_env.server import Dispatcher, serve  # noqa: E402

__all__ = ["JarsWorld", "Dispatcher", "serve", "raw_loop"]


def raw_loop(dispatcher, before=None, after=None):
    """A hand-written loop around a Dispatcher (no stdout guard): ``before(method)`` may
    write to stdout before a response, ``after(response_text, method)`` may rewrite it."""
    import json

    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            method = json.loads(line).get("method")
        except Exception:
            method = None
        if before is not None:
            before(method)
        text = dispatcher.handle_line(line)
        if after is not None:
            text = after(text, method)
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
