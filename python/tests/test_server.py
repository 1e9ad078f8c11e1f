"""The server loop: framing, error codes, parameter checks, the stdout guard, end of file."""

import io
import json
import math
import os
import subprocess
import unittest

import support
from vispred_env import (
    Environment,
    ProtocolError,
    atom,
    bad_state,
    decode_handle,
    description,
    encode_handle,
    failure,
    obj,
    obj_type,
    predicate,
    skill,
    state,
    success,
    task,
)
from vispred_env.env import check_settings, int_setting, resolve_objects
from vispred_env.server import Dispatcher, pddl_predicates, serve

MODEL = """
; a comment (with parentheses
(define (domain tiny)
  (:requirements :strips :typing)
  (:types thing)
  (:predicates (Lit ?t - thing) ; trailing comment
               (Near ?a ?b - thing))
  (:action Toggle :parameters (?t - thing) :precondition () :effect (and (Lit ?t))))
"""


class Tiny(Environment):
    """One lamp; Toggle; the calls it receives are recorded."""

    def __init__(self):
        self.calls = []
        self.closed = False

    def describe(self, settings):
        check_settings(settings, ["size"])
        return description(
            "tiny",
            "one lamp",
            [obj_type("thing", ["lit"])],
            [skill("Toggle", "thing")],
            [predicate("Lit", "thing")],
            initial_model=MODEL,
        )

    def _load(self, handle):
        s = decode_handle(handle, dict)
        if set(s) != {"lit"}:
            raise bad_state()
        return s

    def tasks(self, split, n, seed):
        s = {"lit": False}
        return [task([obj("lamp", "thing")], state(encode_handle(s), {"lamp": {"lit": 0.0}}), [atom("Lit", "lamp")])] * n

    def execute(self, state_, skill_name, args):
        self.calls.append(("execute", skill_name, list(args)))
        if args[0] == "crash":
            raise RuntimeError("the simulator fell over")
        if args[0] == "nan":
            return success(dict(handle="x", features={"lamp": {"lit": float("nan")}}))
        if args[0] == "chatty":
            print("a stray print in env code")
        s = self._load(state_)
        if s["lit"]:
            return failure("already lit")
        return success(state(encode_handle({"lit": True}), {"lamp": {"lit": 1.0}}))

    def goal_holds(self, state_, goal):
        return self._load(state_)["lit"]

    def classify_given(self, state_, predicates):
        self.calls.append(("classify_given", list(predicates)))
        return []

    def close(self):
        self.closed = True


def req(method, params=None, rid=1):
    msg = {"jsonrpc": "2.0", "id": rid, "method": method}
    if params is not None:
        msg["params"] = params
    return json.dumps(msg)


H0 = encode_handle({"lit": False})


class Framing(unittest.TestCase):
    def setUp(self):
        self.log = io.StringIO()
        self.env = Tiny()
        self.d = Dispatcher(self.env, self.log)

    def call(self, line):
        return json.loads(self.d.handle_line(line))

    def err(self, line):
        r = self.call(line)
        self.assertIn("error", r, r)
        return r["error"]

    def test_not_json(self):
        for line in ("hello", "{", "{\"jsonrpc\": \"2.0\", \"id\": 1, \"method\": \"tasks\", \"params\": NaN}", b"\xff\xfe"):
            with self.subTest(line=line):
                r = self.call(line)
                self.assertEqual(r["error"]["code"], -32700)
                self.assertIsNone(r["id"])
                self.assertEqual(r["jsonrpc"], "2.0")

    def test_not_jsonrpc(self):
        cases = [
            "[1, 2]",
            "17",
            json.dumps({"id": 1, "method": "tasks"}),
            json.dumps({"jsonrpc": "1.0", "id": 1, "method": "tasks"}),
            json.dumps({"jsonrpc": "2.0", "method": "tasks"}),
            json.dumps({"jsonrpc": "2.0", "id": 1.5, "method": "tasks"}),
            json.dumps({"jsonrpc": "2.0", "id": True, "method": "tasks"}),
            json.dumps({"jsonrpc": "2.0", "id": 1, "method": 3}),
        ]
        for line in cases:
            with self.subTest(line=line):
                self.assertEqual(self.err(line)["code"], -32600)
        self.assertEqual(self.call(json.dumps({"id": 4, "method": "tasks"}))["id"], 4)

    def test_unknown_method(self):
        r = self.call(req("teleport", {}, rid=9))
        self.assertEqual((r["id"], r["error"]["code"]), (9, -32601))

    def test_optional_methods_default_to_not_found(self):
        self.assertEqual(self.err(req("render", {"state": H0}))["code"], -32601)
        self.assertEqual(self.err(req("perceive", {"state": H0, "questions": []}))["code"], -32601)

    def test_describe_version_and_params(self):
        self.assertEqual(self.err(req("describe", {"protocol": 99, "settings": {}}))["code"], -32001)
        for params, field in (
            ({}, "protocol"),
            ({"protocol": "1"}, "protocol"),
            ({"protocol": 1, "settings": []}, "settings"),
            ({"protocol": 1, "settings": {"size": 3}}, "settings.size"),
            ({"protocol": 1, "settings": {"colour": "red"}}, "settings.colour"),
        ):
            with self.subTest(params=params):
                e = self.err(req("describe", params))
                self.assertEqual((e["code"], e["data"]["field"]), (-32602, field))
        r = self.call(req("describe", {"protocol": 1, "settings": {"size": "3"}}))
        self.assertEqual(r["result"]["protocol"], 1)
        self.assertEqual(self.err(req("describe", [1]))["data"]["field"], "params")

    def test_params_checks(self):
        self.call(req("describe", {"protocol": 1, "settings": {}}))
        cases = [
            ("tasks", {"split": "dev", "n": 1, "seed": 0}, "split"),
            ("tasks", {"split": "train", "n": -1, "seed": 0}, "n"),
            ("tasks", {"split": "train", "n": True, "seed": 0}, "n"),
            ("tasks", {"split": "train", "n": 1, "seed": "0"}, "seed"),
            ("tasks", {"split": "train", "n": 1}, "seed"),
            ("execute", {"skill": {"name": "Toggle", "args": ["lamp"]}}, "state"),
            ("execute", {"state": 5, "skill": {"name": "Toggle", "args": ["lamp"]}}, "state"),
            ("execute", {"state": H0}, "skill"),
            ("execute", {"state": H0, "skill": {"args": ["lamp"]}}, "skill.name"),
            ("execute", {"state": H0, "skill": {"name": "Toggle"}}, "skill.args"),
            ("execute", {"state": H0, "skill": {"name": "Toggle", "args": "lamp"}}, "skill.args"),
            ("execute", {"state": H0, "skill": {"name": "Toggle", "args": [3]}}, "skill.args[0]"),
            ("execute", {"state": H0, "skill": {"name": "Fly", "args": ["lamp"]}}, "skill.name"),
            ("execute", {"state": H0, "skill": {"name": "Toggle", "args": ["lamp", "lamp"]}}, "skill.args"),
            ("execute", {"state": H0, "skill": {"name": "Toggle", "args": []}}, "skill.args"),
            ("goal_holds", {"state": H0}, "goal"),
            ("goal_holds", {"state": H0, "goal": [3]}, "goal[0]"),
            ("goal_holds", {"state": H0, "goal": [{"args": []}]}, "goal[0].predicate"),
            ("goal_holds", {"state": H0, "goal": [atom("Lit", "lamp"), {"predicate": "Lit", "args": [1]}]}, "goal[1].args[0]"),
            ("classify_given", {"state": H0, "predicates": "Lit"}, "predicates"),
            ("classify_given", {"state": H0, "predicates": ["Lit", 2]}, "predicates[1]"),
            ("classify_given", {"state": H0, "predicates": ["Lit", "Dark"]}, "predicates[1]"),
            ("perceive", {"state": H0, "questions": [{"args": ["lamp"]}]}, "questions[0]"),
            ("perceive", {"state": H0, "questions": [{"relation": "inside", "property": "open", "args": []}]}, "questions[0]"),
            ("perceive", {"state": H0, "questions": [{"property": "open"}]}, "questions[0].args"),
            ("perceive", {"state": H0, "questions": [{"property": "colour", "args": ["lamp"]}]}, "questions[0].colour"),
            ("render", {}, "state"),
        ]
        for method, params, field in cases:
            with self.subTest(method=method, params=params):
                e = self.err(req(method, params))
                self.assertEqual(e["code"], -32602, e)
                self.assertEqual(e["data"]["field"], field)
        # None of these reached the environment's execute.
        self.assertEqual([c for c in self.env.calls if c[0] == "execute"], [])

    def test_names_are_canonicalised(self):
        r = self.call(req("execute", {"state": H0, "skill": {"name": "toggle", "args": ["lamp"]}}))
        self.assertTrue(r["result"]["success"])
        self.assertEqual(self.env.calls[-1], ("execute", "Toggle", ["lamp"]))
        self.call(req("classify_given", {"state": H0, "predicates": ["near", "LIT"]}))
        self.assertEqual(self.env.calls[-1], ("classify_given", ["Near", "Lit"]))

    def test_garbage_handle(self):
        for h in ("garbage", "[]", '{"dark": 1}'):
            with self.subTest(handle=h):
                e = self.err(req("goal_holds", {"state": h, "goal": []}))
                self.assertEqual((e["code"], e["data"]["field"]), (-32000, "state"))

    def test_env_exception(self):
        e = self.err(req("execute", {"state": H0, "skill": {"name": "Toggle", "args": ["crash"]}}))
        self.assertEqual(e["code"], -32002)
        self.assertIn("the simulator fell over", e["message"])
        self.assertIn("Traceback", self.log.getvalue())
        self.assertIn("RuntimeError", self.log.getvalue())

    def test_result_not_json(self):
        e = self.err(req("execute", {"state": H0, "skill": {"name": "Toggle", "args": ["nan"]}}))
        self.assertEqual(e["code"], -32002)

    def test_results_are_wrapped(self):
        self.assertEqual(len(self.call(req("tasks", {"split": "train", "n": 3, "seed": 1}))["result"]["tasks"]), 3)
        self.assertEqual(self.call(req("goal_holds", {"state": H0, "goal": []}))["result"], {"holds": False})
        self.assertEqual(self.call(req("classify_given", {"state": H0, "predicates": []}))["result"], {"atoms": []})

    def test_stray_print_goes_to_the_log(self):
        out = io.StringIO()
        lines = [
            req("describe", {"protocol": 1, "settings": {}}, 1),
            req("execute", {"state": H0, "skill": {"name": "Toggle", "args": ["chatty"]}}, 2),
        ]
        serve(self.env, stdin=io.StringIO("\n".join(lines) + "\n"), stdout=out, stderr=self.log)
        got = out.getvalue().splitlines()
        self.assertEqual([json.loads(x)["id"] for x in got], [1, 2])
        self.assertIn("a stray print in env code", self.log.getvalue())


class Loop(unittest.TestCase):
    def test_eof_blank_lines_and_last_line_without_newline(self):
        env = Tiny()
        text = "\n  \n" + req("tasks", {"split": "train", "n": 1, "seed": 0}, 1) + "\n\n" + req("goal_holds", {"state": H0, "goal": []}, 2)
        out = io.StringIO()
        self.assertEqual(serve(env, stdin=io.StringIO(text), stdout=out, stderr=io.StringIO()), 0)
        self.assertEqual([json.loads(x)["id"] for x in out.getvalue().splitlines()], [1, 2])
        self.assertTrue(env.closed)

    def test_binary_streams(self):
        out = io.BytesIO()
        inp = io.BytesIO((req("describe", {"protocol": 1}, 5) + "\n").encode())
        serve(Tiny(), stdin=inp, stdout=out, stderr=io.StringIO())
        self.assertEqual(json.loads(out.getvalue().decode())["id"], 5)

    def test_serve_accepts_a_factory(self):
        out = io.StringIO()
        serve(Tiny, stdin=io.StringIO(req("describe", {"protocol": 1}) + "\n"), stdout=out, stderr=io.StringIO())
        self.assertEqual(json.loads(out.getvalue())["result"]["name"], "tiny")

    def test_call_before_describe(self):
        d = Dispatcher(Tiny(), io.StringIO())
        r = json.loads(d.handle_line(req("execute", {"state": H0, "skill": {"name": "Fly", "args": ["lamp"]}})))
        self.assertEqual(r["error"]["data"]["field"], "skill.name")


class Process(unittest.TestCase):
    """The server as a child process, with the real standard streams."""

    def run_child(self, cmd, lines, timeout=20):
        p = subprocess.run(
            cmd,
            input="".join(x + "\n" for x in lines).encode(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            timeout=timeout,
            cwd=support.TESTS,
        )
        return p

    def test_stray_output_never_reaches_stdout(self):
        lines = [
            req("describe", {"protocol": 1, "settings": {}}, 1),
            req("tasks", {"split": "train", "n": 1, "seed": 3}, 2),
        ]
        p = self.run_child([support.PY, os.path.join(support.TESTS, "stray_print_env.py")], lines)
        out = p.stdout.decode().splitlines()
        self.assertEqual(len(out), 2, p.stdout)
        h = json.loads(out[1])["result"]["tasks"][0]["state"]["handle"]
        p = self.run_child(
            [support.PY, os.path.join(support.TESTS, "stray_print_env.py")],
            lines[:1] + [req("execute", {"state": h, "skill": {"name": "Pick", "args": ["robot", "item0"]}}, 2)],
        )
        out = p.stdout.decode().splitlines()
        self.assertEqual([json.loads(x)["id"] for x in out], [1, 2])
        self.assertTrue(json.loads(out[1])["result"]["success"])
        err = p.stderr.decode()
        for chatter in ("constructing the world", "a C library says hello", "describing", "executing Pick", "more chatter", "printf from C"):
            self.assertIn(chatter, err)
        self.assertEqual(p.returncode, 0)

    def test_exits_at_eof(self):
        p = subprocess.Popen(support.JARS_CMD, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        p.stdin.write((req("describe", {"protocol": 1, "settings": {}}) + "\n").encode())
        p.stdin.flush()
        self.assertEqual(json.loads(p.stdout.readline())["id"], 1)
        p.stdin.close()
        self.assertEqual(p.wait(timeout=2), 0)
        self.assertEqual(p.stdout.read(), b"")
        p.stdout.close()
        p.stderr.close()


class Helpers(unittest.TestCase):
    def test_handles(self):
        a = encode_handle({"b": [1, 2], "a": {"y": 1.5, "x": None}})
        self.assertEqual(a, '{"a":{"x":null,"y":1.5},"b":[1,2]}')
        self.assertEqual(decode_handle(a), {"a": {"x": None, "y": 1.5}, "b": [1, 2]})
        self.assertEqual(encode_handle({"a": 1, "b": 2}), encode_handle({"b": 2, "a": 1}))
        with self.assertRaises(ValueError):
            encode_handle({"x": math.inf})
        for bad in ("", "{", "[1]", "\u00a7"):
            with self.subTest(handle=bad), self.assertRaises(ProtocolError) as cm:
                decode_handle(bad, dict)
            self.assertEqual((cm.exception.code, cm.exception.field), (-32000, "state"))
        self.assertEqual(decode_handle("[1]", list), [1])

    def test_protocol_error(self):
        e = ProtocolError(-32602, "bad", field="skill.args[1]")
        self.assertEqual(e.to_error(), {"code": -32602, "message": "bad", "data": {"field": "skill.args[1]"}})
        self.assertEqual(ProtocolError(-32002, "x").to_error(), {"code": -32002, "message": "x"})

    def test_settings(self):
        check_settings({"a": "1"}, ["a", "b"])
        with self.assertRaises(ProtocolError) as cm:
            check_settings({"c": "1"}, ["a"])
        self.assertEqual(cm.exception.field, "settings.c")
        self.assertEqual(int_setting("n", " 4 ", 1, 5), 4)
        for v in ("x", "0", "9", "1.5"):
            with self.subTest(v=v), self.assertRaises(ProtocolError) as cm:
                int_setting("n", v, 1, 5)
            self.assertEqual((cm.exception.code, cm.exception.field), (-32602, "settings.n"))

    def test_resolve_objects(self):
        objs = [obj("Robby", "robot"), obj("b0", "block"), obj("h0", "heavy")]
        parents = {"heavy": "block", "block": None, "robot": None}
        self.assertEqual(resolve_objects(["robby", "H0"], ["robot", "block"], objs, parents=parents), ["Robby", "h0"])
        for args, field in ((["robby"], "skill.args"), (["nobody", "b0"], "skill.args[0]"), (["robby", "robby"], "skill.args[1]")):
            with self.subTest(args=args), self.assertRaises(ProtocolError) as cm:
                resolve_objects(args, ["robot", "block"], objs, parents=parents)
            self.assertEqual(cm.exception.field, field)

    def test_pddl_predicates(self):
        self.assertEqual(pddl_predicates(MODEL), {"Lit": 1, "Near": 2})
        self.assertEqual(pddl_predicates(None), {})
        self.assertEqual(pddl_predicates("(define (domain x))"), {})


if __name__ == "__main__":
    unittest.main()
