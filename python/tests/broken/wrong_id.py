"""Broken: answers tasks with the request's id plus one."""

import json

from _common import Dispatcher, JarsWorld, raw_loop


def after(text, method):
    if method != "tasks":
        return text
    msg = json.loads(text)
    msg["id"] += 1
    return json.dumps(msg)


raw_loop(Dispatcher(JarsWorld()), after=after)
