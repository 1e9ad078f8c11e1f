"""A one-counter world written straight from docs/env-protocol.md, without vispred_env.

It proves the document is enough to write an environment: plain json, sys, zlib and struct.
One object, the counter ``c`` (type ``counter``, feature ``value``); skills ``Inc`` (fails at
3) and ``Reset``; goal predicate ``Full`` (value 3); given predicate ``Zero``; a 32 x 8 render
with the counter as a bar; no ``perceive``.
"""

import base64
import json
import struct
import sys
import zlib

DESCRIBE = {
    "protocol": 1,
    "name": "counter",
    "summary": "One counter; Inc adds one up to 3, Reset sets it to 0. Goal: the counter is full.",
    "types": [
        {
            "name": "counter",
            "parent": None,
            "features": [
                {"name": "value", "visible": True},
                {"name": "bbox_left", "visible": True},
                {"name": "bbox_right", "visible": True},
                {"name": "bbox_upper", "visible": True},
                {"name": "bbox_lower", "visible": True},
            ],
        }
    ],
    "skills": [{"name": "Inc", "params": ["counter"]}, {"name": "Reset", "params": ["counter"]}],
    "goal_predicates": [{"name": "Full", "params": ["counter"]}],
    "initial_model": (
        "(define (domain counter) (:requirements :strips :typing) (:types counter)"
        " (:predicates (Full ?c - counter) (Zero ?c - counter))"
        " (:action Inc :parameters (?c - counter) :precondition () :effect (and (not (Zero ?c))))"
        " (:action Reset :parameters (?c - counter) :precondition ()"
        " :effect (and (Zero ?c) (not (Full ?c)))))"
    ),
    "settings": [],
    "max_skill_calls": 10,
    "num_tasks": {"train": 5, "test": 5},
    "perceive": False,
}
SKILLS = {"inc": "Inc", "reset": "Reset"}
GIVEN = {"zero": "Zero", "full": "Full"}
W, H = 32, 8


class Err(Exception):
    def __init__(self, code, message, field=None):
        Exception.__init__(self, message)
        self.code, self.message, self.field = code, message, field


def state_of(value):
    feats = {"value": float(value), "bbox_left": 0.0, "bbox_right": 0.0, "bbox_upper": 0.0, "bbox_lower": 0.0}
    return {"handle": "counter:%d" % value, "features": {"c": feats}}


def load(params):
    h = params.get("state")
    if not isinstance(h, str):
        raise Err(-32602, "state must be a string", "state")
    if not h.startswith("counter:") or h[8:] not in ("0", "1", "2", "3"):
        raise Err(-32000, "not a counter state", "state")
    return int(h[8:])


def png(width, height, colour_type, rows):
    raw = b"".join(b"\x00" + r for r in rows)

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def need_object(args, i=0):
    if args[i].lower() != "c":
        raise Err(-32602, "no object %r" % args[i], "skill.args[%d]" % i)


def check_atoms(atoms, field):
    if not isinstance(atoms, list):
        raise Err(-32602, "must be a list", field)
    for i, a in enumerate(atoms):
        if not isinstance(a, dict) or not isinstance(a.get("predicate"), str) or not isinstance(a.get("args"), list):
            raise Err(-32602, "not an atom", "%s[%d]" % (field, i))


def handle(method, params):
    if method == "describe":
        if not isinstance(params.get("protocol"), int):
            raise Err(-32602, "protocol must be an integer", "protocol")
        if params["protocol"] != 1:
            raise Err(-32001, "only protocol 1 is spoken")
        settings = params.get("settings", {})
        if not isinstance(settings, dict):
            raise Err(-32602, "settings must be an object", "settings")
        for key in settings:
            raise Err(-32602, "no setting %r" % key, "settings." + key)
        return DESCRIBE
    if method == "tasks":
        split, n, seed = params.get("split"), params.get("n"), params.get("seed")
        if split not in ("train", "test"):
            raise Err(-32602, "split must be train or test", "split")
        if not isinstance(n, int) or isinstance(n, bool) or n < 0:
            raise Err(-32602, "n must be a non-negative integer", "n")
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise Err(-32602, "seed must be an integer", "seed")
        offset = 0 if split == "train" else 1
        return {
            "tasks": [
                {
                    "objects": [{"name": "c", "type": "counter"}],
                    "state": state_of((seed * 3 + i + offset) % 3),
                    "goal": [{"predicate": "Full", "args": ["c"]}],
                }
                for i in range(n)
            ]
        }
    if method == "execute":
        skill = params.get("skill")
        if not isinstance(skill, dict):
            raise Err(-32602, "skill must be an object", "skill")
        name, args = skill.get("name"), skill.get("args")
        if not isinstance(name, str) or name.lower() not in SKILLS:
            raise Err(-32602, "no such skill", "skill.name")
        if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
            raise Err(-32602, "args must be a list of names", "skill.args")
        if len(args) != 1:
            raise Err(-32602, "one argument expected", "skill.args")
        value = load(params)
        need_object(args)
        if SKILLS[name.lower()] == "Inc":
            if value == 3:
                return {"success": False, "reason": "the counter is at its maximum"}
            return {"success": True, "state": state_of(value + 1)}
        return {"success": True, "state": state_of(0)}
    if method == "render":
        value = load(params)
        bar = 8 * (value + 1)
        rgb = [bytes([200, 30, 30] * bar + [255, 255, 255] * (W - bar)) for _ in range(H)]
        mask = [bytes([1] * bar + [0] * (W - bar)) for _ in range(H)]
        return {
            "width": W,
            "height": H,
            "image": base64.b64encode(png(W, H, 2, rgb)).decode(),
            "mask": base64.b64encode(png(W, H, 0, mask)).decode(),
        }
    if method == "goal_holds":
        value = load(params)
        check_atoms(params.get("goal"), "goal")
        for i, a in enumerate(params["goal"]):
            pred = GIVEN.get(a["predicate"].lower())
            if pred is None:
                raise Err(-32602, "unknown predicate", "goal[%d].predicate" % i)
            if pred == "Full" and value != 3 or pred == "Zero" and value != 0:
                return {"holds": False}
        return {"holds": True}
    if method == "classify_given":
        value = load(params)
        preds = params.get("predicates")
        if not isinstance(preds, list):
            raise Err(-32602, "predicates must be a list", "predicates")
        atoms = []
        for i, p in enumerate(preds):
            if not isinstance(p, str) or p.lower() not in GIVEN:
                raise Err(-32602, "not a predicate of initial_model", "predicates[%d]" % i)
            if GIVEN[p.lower()] == "Zero" and value == 0 or GIVEN[p.lower()] == "Full" and value == 3:
                atoms.append({"predicate": GIVEN[p.lower()], "args": ["c"]})
        return {"atoms": atoms}
    raise Err(-32601, "no method %r" % method)


def respond(line):
    try:
        msg = json.loads(line)
    except ValueError:
        return {"jsonrpc": "2.0", "id": None, "error": {"code": -32700, "message": "not JSON"}}
    rid = msg.get("id") if isinstance(msg, dict) else None
    if not isinstance(msg, dict) or msg.get("jsonrpc") != "2.0" or not isinstance(rid, int) or not isinstance(msg.get("method"), str):
        return {"jsonrpc": "2.0", "id": rid, "error": {"code": -32600, "message": "not a JSON-RPC 2.0 request"}}
    params = msg.get("params", {})
    try:
        if not isinstance(params, dict):
            raise Err(-32602, "params must be an object", "params")
        return {"jsonrpc": "2.0", "id": rid, "result": handle(msg["method"], params)}
    except Err as e:
        err = {"code": e.code, "message": e.message}
        if e.field is not None:
            err["data"] = {"field": e.field}
        return {"jsonrpc": "2.0", "id": rid, "error": err}
    except Exception as e:
        sys.stderr.write("raw_env: %r\n" % (e,))
        return {"jsonrpc": "2.0", "id": rid, "error": {"code": -32002, "message": str(e)}}


def main():
    for line in sys.stdin:
        if line.strip():
            sys.stdout.write(json.dumps(respond(line)) + "\n")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
