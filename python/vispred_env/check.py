"""Check an environment against the protocol (``docs/env-protocol.md``, version 1).

Usage::

    python3 -m vispred_env.check "python3 -m my_world --size 3"
    python3 -m vispred_env.check [--timeout S] [--set KEY=VALUE ...] -- python3 -m my_world

The checker starts the command as a child process (split like a shell would, without a
shell, when given as one word), and drives it through every call with valid input — describe;
tasks of both splits for a few seeds (count, determinism, the prefix property, objects,
features and goals against describe); execute of every skill over argument tuples of the right
types, from task starts and the states they lead to; render (the PNGs decode, sizes match, mask
values are in range); goal_holds; classify_given; perceive when offered — and with invalid
input (an unknown method, wrong parameters, a garbage handle, a line that is not JSON, a
request that is not JSON-RPC, protocol 99, an unknown setting, an unknown skill, wrong argument
counts and objects). It restarts the child to check that describe, tasks and old handles give
the same answers in a new process, and that the child exits at end of file on standard input.

Each problem is one line ``FAIL method: field: what (got VALUE)``; ``WARN`` lines are advice
that does not fail the check. The exit code is 0 when everything conforms, 1 otherwise, 2 for
bad usage. From Python: ``check(cmd) -> list of Problem``.
"""

import itertools
import json
import math
import os
import queue
import re
import shlex
import subprocess
import sys
import tempfile
import threading
from typing import IO, Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Set, Tuple

from .images import read_png, unb64
from .protocol import (
    BAD_STATE,
    BBOX_FEATURES,
    COLOURS,
    INVALID_PARAMS,
    INVALID_REQUEST,
    MAX_FINGERPRINT_LEN,
    MAX_HANDLE_BYTES,
    METHOD_NOT_FOUND,
    PARSE_ERROR,
    PROPERTIES,
    PROTOCOL_VERSION,
    RELATIONS,
    UNSUPPORTED_VERSION,
    is_valid_name,
)
from .server import pddl_predicates

__all__ = ["Problem", "check", "main", "DEFAULT_TIMEOUT"]

DEFAULT_TIMEOUT = 30.0
EXIT_GRACE = 2.0
SEEDS = (0, 1, 7)
N_TASKS = 4
K_PREFIX = 2
MAX_STATES_PER_TASK = 5
MAX_TUPLES_PER_SKILL = 6
MAX_RESTARTS = 6
GARBAGE_HANDLE = "vispred-check: this is not a handle \u00a7%%"


class Problem(NamedTuple):
    """One finding: ``FAIL method: field: what (got VALUE)`` (``WARN`` when ``warning``)."""

    method: str
    field: str
    what: str
    got: Optional[str] = None
    warning: bool = False

    def __str__(self) -> str:
        s = "%s %s: %s: %s" % ("WARN" if self.warning else "FAIL", self.method, self.field, self.what)
        if self.got is not None:
            s += " (got %s)" % self.got
        return s


def _show(v: Any, limit: int = 80) -> str:
    try:
        s = json.dumps(v, ensure_ascii=False, allow_nan=True)
    except (TypeError, ValueError):
        s = repr(v)
    if len(s) > limit:
        s = s[: limit - 1] + "\u2026"
    return s


class _NotJSONConstant(ValueError):
    pass


def _reject_constant(name: str) -> Any:
    raise _NotJSONConstant(name)


def _canon(v: Any) -> str:
    return json.dumps(v, sort_keys=True, separators=(",", ":"), allow_nan=True)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# --- the child --------------------------------------------------------------------------------


class _Child:
    """The environment as a child process, with a line reader thread on its stdout."""

    def __init__(self, cmd: Sequence[str]) -> None:
        self.err: IO[bytes] = tempfile.TemporaryFile()
        try:
            self.proc = subprocess.Popen(
                list(cmd),
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=self.err,
            )
        except BaseException:
            self.err.close()
            raise
        self.lines: "queue.Queue[Optional[bytes]]" = queue.Queue()
        t = threading.Thread(target=self._pump, daemon=True)
        t.start()

    def _pump(self) -> None:
        out = self.proc.stdout
        assert out is not None
        try:
            while True:
                line = out.readline()
                if not line:
                    break
                self.lines.put(line)
        except (OSError, ValueError):
            pass
        finally:
            # Only this thread closes stdout: closing it from another one while a read is
            # under way would let that read go on on a reused descriptor.
            try:
                out.close()
            except OSError:
                pass
        self.lines.put(None)

    def send(self, data: bytes) -> bool:
        stdin = self.proc.stdin
        assert stdin is not None
        try:
            stdin.write(data)
            stdin.flush()
            return True
        except (OSError, ValueError):
            return False

    def read(self, timeout: Optional[float]) -> Optional[bytes]:
        """The next line; ``None`` at end of file; raises ``queue.Empty`` on timeout."""
        return self.lines.get(timeout=timeout)

    def last_stderr_line(self) -> str:
        try:
            self.err.flush()
            self.err.seek(0, os.SEEK_END)
            size = self.err.tell()
            self.err.seek(max(0, size - 4096))
            tail = self.err.read().decode("utf-8", "replace")
        except OSError:
            return ""
        lines = [ln.strip() for ln in tail.splitlines() if ln.strip()]
        return lines[-1] if lines else ""

    def status(self) -> Optional[int]:
        try:
            return self.proc.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            return None

    def close(self, grace: float) -> bool:
        """Close stdin; whether the child exited within ``grace`` seconds (it is killed if not)."""
        stdin = self.proc.stdin
        try:
            if stdin is not None:
                stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=grace)
            ok = True
        except subprocess.TimeoutExpired:
            ok = False
            self.kill()
        self.err.close()
        return ok

    def kill(self) -> None:
        try:
            self.proc.kill()
            self.proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            pass
        try:
            if self.proc.stdin is not None:
                self.proc.stdin.close()
        except OSError:
            pass


class _Reply(NamedTuple):
    result: Any  # the result when there is no error
    error: Optional[Dict[str, Any]]
    id: Any


class _GiveUp(Exception):
    def __init__(self, reported: bool = False) -> None:
        super().__init__()
        self.reported = reported


# --- what describe said -------------------------------------------------------------------------


class _Type(NamedTuple):
    name: str
    parent: Optional[str]
    features: List[Tuple[str, bool]]


class _Spec:
    def __init__(self) -> None:
        self.types: Dict[str, _Type] = {}
        self.skills: List[Tuple[str, List[str]]] = []
        self.goal_preds: Dict[str, Tuple[str, List[str]]] = {}
        self.given: Dict[str, Tuple[str, int]] = {}
        self.perceive = False

    def type_of(self, name: str) -> Optional[_Type]:
        return self.types.get(name.lower())

    def is_a(self, t: str, want: str) -> bool:
        seen = 0
        cur: Optional[str] = t
        while cur is not None and seen <= len(self.types):
            if cur.lower() == want.lower():
                return True
            ty = self.type_of(cur)
            cur = ty.parent if ty is not None else None
            seen += 1
        return False


class _Task(NamedTuple):
    objects: List[Tuple[str, str]]  # (name, type), in order
    state: Dict[str, Any]
    goal: List[Dict[str, Any]]


# --- the checker --------------------------------------------------------------------------------


class _Checker:
    def __init__(self, cmd: Sequence[str], timeout: Optional[float], settings: Mapping[str, str]) -> None:
        self.cmd = list(cmd)
        self.timeout = timeout if timeout and timeout > 0 else None
        self.settings = dict(settings)
        self.problems: List[Problem] = []
        self._seen: Set[Tuple[str, str, str, bool]] = set()
        self.child: Optional[_Child] = None
        self.next_id = 1
        self.calls = 0
        self.starts = 0
        self.dead_methods: Set[str] = set()
        self.spec = _Spec()
        self.describe_result: Any = None
        self.first_tasks: Dict[Tuple[str, int], str] = {}  # (split, seed) -> canonical tasks
        self.handle_calls: List[Tuple[Dict[str, Any], str]] = []  # execute calls to replay
        self.renders = False  # render answered with a result

    # -- reporting -----------------------------------------------------------------------------

    def fail(self, method: str, field: str, what: str, got: Any = ..., warning: bool = False) -> None:
        key = (method, re.sub(r"\[\d+\]", "[]", field), re.sub(r"\s*\([^()]*\)", "", what), warning)
        if key in self._seen:
            return
        self._seen.add(key)
        self.problems.append(Problem(method, field, what, None if got is ... else _show(got), warning))

    def warn(self, method: str, field: str, what: str, got: Any = ...) -> None:
        self.fail(method, field, what, got, warning=True)

    # -- transport -----------------------------------------------------------------------------

    def _start(self) -> _Child:
        if self.starts > MAX_RESTARTS:
            raise _GiveUp()
        self.starts += 1
        try:
            child = _Child(self.cmd)
        except OSError as e:
            self.fail("(start)", "command", "cannot start the command: %s" % e, " ".join(self.cmd))
            raise _GiveUp(reported=True) from None
        self.child = child
        if self.describe_result is not None:
            # A restart: describe again, as vispred does.
            r = self.call("describe", {"protocol": PROTOCOL_VERSION, "settings": self.settings})
            if r is None:
                raise _GiveUp()
        return child

    def _drop_child(self) -> None:
        if self.child is not None:
            self.child.kill()
            try:
                self.child.err.close()
            except OSError:
                pass
        self.child = None

    def _exit_note(self, child: _Child) -> str:
        status = child.status()
        last = child.last_stderr_line()
        s = "exit status %s" % ("unknown" if status is None else status)
        if last:
            s += "; last stderr line: %s" % (last[:160],)
        return s

    def call(self, method: str, params: Any, raw: Optional[bytes] = None, label: Optional[str] = None) -> Optional[_Reply]:
        """Send one request (or the ``raw`` line) and read its response. ``None`` when the
        transport failed (a problem is recorded and the child dropped)."""
        name = label or method
        if name in self.dead_methods:
            return None
        child = self.child if self.child is not None else self._start()
        rid: Optional[int]
        if raw is None:
            rid = self.next_id
            self.next_id += 1
            line = json.dumps({"jsonrpc": "2.0", "id": rid, "method": method, "params": params}) + "\n"
            data = line.encode("utf-8")
        else:
            rid = None
            data = raw
        self.calls += 1
        if not child.send(data):
            self.fail(name, "(request)", "the child stopped reading its stdin (%s)" % self._exit_note(child))
            self.dead_methods.add(name)
            self._drop_child()
            return None
        try:
            line_b = child.read(self.timeout)
        except queue.Empty:
            self.fail(name, "(response)", "no response within %g s" % (self.timeout or 0))
            self.dead_methods.add(name)
            self._drop_child()
            return None
        if line_b is None:
            self.fail(name, "(response)", "the child exited instead of answering (%s)" % self._exit_note(child))
            self.dead_methods.add(name)
            self._drop_child()
            return None
        try:
            text = line_b.decode("utf-8")
            msg = json.loads(text, parse_constant=_reject_constant)
        except _NotJSONConstant as e:
            self.fail(name, "(response)", "the response holds %s, which is not JSON" % e)
            self.dead_methods.add(name)
            self._drop_child()
            return None
        except (UnicodeDecodeError, ValueError):
            self.fail(name, "(response)", "the response line is not JSON (stdout must carry responses only)", line_b.decode("utf-8", "replace").strip())
            self.dead_methods.add(name)
            self._drop_child()
            return None
        if not isinstance(msg, dict):
            self.fail(name, "(response)", "the response is not a JSON object", msg)
            self.dead_methods.add(name)
            self._drop_child()
            return None
        if msg.get("jsonrpc") != "2.0":
            self.fail(name, "jsonrpc", 'the response\'s "jsonrpc" is not "2.0"', msg.get("jsonrpc"))
        if raw is None:
            if msg.get("id") != rid or not _is_int(msg.get("id")):
                self.fail(name, "id", "the response's id is not the request's (%s)" % rid, msg.get("id"))
                self.dead_methods.add(name)
                self._drop_child()
                return None
        has_result, has_error = "result" in msg, "error" in msg
        if has_result == has_error:
            self.fail(name, "(response)", "a response has exactly one of result and error", sorted(msg))
            return None
        if has_error:
            err = msg["error"]
            if not isinstance(err, dict):
                self.fail(name, "error", "the error is not an object", err)
                return None
            if not _is_int(err.get("code")):
                self.fail(name, "error.code", "the error code is not an integer", err.get("code"))
                return None
            if not isinstance(err.get("message"), str):
                self.fail(name, "error.message", "the error message is not a string", err.get("message"))
            edata: Any = err.get("data")
            if edata is not None:
                if not isinstance(edata, dict):
                    self.fail(name, "error.data", "the error's data is not an object", edata)
                elif "field" in edata and not isinstance(edata["field"], str):
                    self.fail(name, "error.data.field", "the error's data.field is not a string", edata["field"])
            return _Reply(None, err, msg.get("id"))
        return _Reply(msg["result"], None, msg.get("id"))

    def expect_result(self, method: str, params: Any, what: str = "") -> Optional[Any]:
        """The result of a call that should succeed, else ``None`` (with a problem)."""
        r = self.call(method, params)
        if r is None:
            return None
        if r.error is not None:
            self.fail(
                method,
                "error",
                "unexpected error %s%s" % (r.error.get("code"), (" " + what) if what else ""),
                r.error.get("message"),
            )
            return None
        return r.result

    def expect_error(
        self,
        method: str,
        params: Any,
        code: int,
        what: str,
        field: Optional[str] = None,
        field_prefix: bool = False,
        raw: Optional[bytes] = None,
        label: Optional[str] = None,
    ) -> None:
        name = label or method
        r = self.call(method, params, raw=raw, label=label)
        if r is None:
            return
        if r.error is None:
            self.fail(name, "(error)", "%s: expected error %d, got a result" % (what, code))
            return
        if r.error.get("code") != code:
            self.fail(name, "error.code", "%s: expected error %d" % (what, code), r.error.get("code"))
            return
        if code == PARSE_ERROR and r.id is not None:
            self.warn(name, "id", "the id of a response to a line that is not JSON should be null", r.id)
        if field is not None:
            data = r.error.get("data")
            got = data.get("field") if isinstance(data, dict) else None
            ok = isinstance(got, str) and (got.startswith(field) if field_prefix else got.lower() == field.lower())
            if not ok:
                self.fail(name, "error.data.field", "%s: expected data.field %s%s" % (what, field, "…" if field_prefix else ""), got)

    # -- describe ------------------------------------------------------------------------------

    def check_describe(self, d: Any) -> bool:
        m = "describe"
        if not isinstance(d, dict):
            self.fail(m, "result", "not an object", d)
            return False
        spec = _Spec()
        if d.get("protocol") != PROTOCOL_VERSION:
            self.fail(m, "protocol", "must be %d" % PROTOCOL_VERSION, d.get("protocol"))
        if not isinstance(d.get("name"), str) or not d.get("name"):
            self.fail(m, "name", "missing or not a non-empty string", d.get("name"))
        if "summary" not in d:
            self.warn(m, "summary", "missing (vispred takes an empty one)")
        elif not isinstance(d["summary"], str):
            self.fail(m, "summary", "not a string", d["summary"])
        types = d.get("types")
        if not isinstance(types, list):
            self.fail(m, "types", "missing or not a list", types)
            return False
        for i, t in enumerate(types):
            f = "types[%d]" % i
            if not isinstance(t, dict):
                self.fail(m, f, "not an object", t)
                continue
            name: Any = t.get("name")
            if not is_valid_name(name):
                self.fail(m, f + ".name", "not a valid name", name)
                continue
            if name.lower() in spec.types:
                self.fail(m, f + ".name", "duplicate type name (names compare case-insensitively)", name)
                continue
            parent = t.get("parent", None)
            if parent is not None and (not isinstance(parent, str) or parent.lower() not in spec.types):
                self.fail(m, f + ".parent", "not null nor the name of a type listed before", parent)
                parent = None
            if "parent" not in t:
                self.warn(m, f + ".parent", "missing (null for none; vispred takes null)")
            feats: List[Tuple[str, bool]] = []
            fl = t.get("features", [])
            if not isinstance(fl, list):
                self.fail(m, f + ".features", "not a list", fl)
                fl = []
            names: Set[str] = set()
            for j, ft in enumerate(fl):
                ff = "%s.features[%d]" % (f, j)
                if not isinstance(ft, dict):
                    self.fail(m, ff, "not an object", ft)
                    continue
                fname: Any = ft.get("name")
                if not is_valid_name(fname):
                    self.fail(m, ff + ".name", "not a valid name", fname)
                    continue
                if fname.lower() in names:
                    self.fail(m, ff + ".name", "duplicate feature name", fname)
                    continue
                if not isinstance(ft.get("visible"), bool):
                    self.fail(m, ff + ".visible", "missing or not a boolean", ft.get("visible"))
                names.add(fname.lower())
                feats.append((fname, ft.get("visible") is not False))
            boxed = [b for b in BBOX_FEATURES if b in names]
            if boxed and len(boxed) != len(BBOX_FEATURES):
                self.warn(m, f + ".features", "declares some but not all of %s" % ", ".join(BBOX_FEATURES))
            spec.types[name.lower()] = _Type(name, parent, feats)
        skills = d.get("skills")
        if not isinstance(skills, list):
            self.fail(m, "skills", "missing or not a list", skills)
            skills = []
        seen: Set[str] = set()
        for i, s in enumerate(skills):
            sig = self._signature(m, "skills[%d]" % i, s, spec, seen)
            if sig is not None:
                spec.skills.append(sig)
        goal_preds = d.get("goal_predicates")
        if not isinstance(goal_preds, list):
            self.fail(m, "goal_predicates", "missing or not a list", goal_preds)
            goal_preds = []
        seen = set()
        for i, p in enumerate(goal_preds):
            sig = self._signature(m, "goal_predicates[%d]" % i, p, spec, seen)
            if sig is not None:
                spec.goal_preds[sig[0].lower()] = sig
        model = d.get("initial_model", None)
        if model is not None:
            if not isinstance(model, str):
                self.fail(m, "initial_model", "not a string or null", model)
            else:
                if model.count("(") != model.count(")"):
                    self.warn(m, "initial_model", "parentheses do not balance")
                preds = pddl_predicates(model)
                if not preds:
                    self.warn(m, "initial_model", "declares no predicates")
                spec.given = {k.lower(): (k, v) for k, v in preds.items()}
        settings = d.get("settings")
        if settings is None:
            self.warn(m, "settings", "missing ([] for none; vispred takes [])")
            settings = []
        if not isinstance(settings, list):
            self.fail(m, "settings", "not a list", settings)
            settings = []
        for i, s in enumerate(settings):
            f = "settings[%d]" % i
            if not isinstance(s, dict):
                self.fail(m, f, "not an object", s)
                continue
            for k in ("key", "value"):
                if not isinstance(s.get(k), str):
                    self.fail(m, "%s.%s" % (f, k), "missing or not a string", s.get(k))
            if not isinstance(s.get("doc"), str):
                self.warn(m, f + ".doc", "missing or not a string", s.get("doc"))
        rd = d.get("run_defaults", None)
        if rd is not None:
            if not isinstance(rd, list):
                self.fail(m, "run_defaults", "not a list", rd)
            else:
                for i, s in enumerate(rd):
                    if not isinstance(s, dict) or not isinstance(s.get("key"), str) or not isinstance(s.get("value"), str):
                        self.fail(m, "run_defaults[%d]" % i, "not {key, value} strings", s)
        msc = d.get("max_skill_calls", None)
        if msc is not None and (not _is_int(msc) or msc < 0):
            self.fail(m, "max_skill_calls", "not a non-negative integer or null", msc)
        nt = d.get("num_tasks", None)
        if nt is not None:
            if not isinstance(nt, dict):
                self.fail(m, "num_tasks", "not an object", nt)
            else:
                for k in ("train", "test"):
                    v: Any = nt.get(k)
                    if not _is_int(v) or v < 0:
                        self.fail(m, "num_tasks." + k, "not a non-negative integer", nt.get(k))
        pv = d.get("perceive", False)
        if pv is None:
            pv = False
        if not isinstance(pv, bool):
            self.fail(m, "perceive", "not a boolean", pv)
            pv = False
        spec.perceive = pv
        self.spec = spec
        return True

    def _signature(self, m: str, f: str, s: Any, spec: _Spec, seen: Set[str]) -> Optional[Tuple[str, List[str]]]:
        if not isinstance(s, dict):
            self.fail(m, f, "not an object", s)
            return None
        name: Any = s.get("name")
        if not is_valid_name(name):
            self.fail(m, f + ".name", "not a valid name", name)
            return None
        if name.lower() in seen:
            self.fail(m, f + ".name", "duplicate name (names compare case-insensitively)", name)
            return None
        seen.add(name.lower())
        params = s.get("params")
        if not isinstance(params, list):
            self.fail(m, f + ".params", "missing or not a list", params)
            return None
        out: List[str] = []
        for j, p in enumerate(params):
            if not isinstance(p, str) or spec.type_of(p) is None:
                self.fail(m, "%s.params[%d]" % (f, j), "not a declared type", p)
                return None
            declared = spec.type_of(p)
            assert declared is not None
            out.append(declared.name)
        return (name, out)

    # -- values --------------------------------------------------------------------------------

    def check_objects(self, m: str, f: str, objs: Any) -> Optional[List[Tuple[str, str]]]:
        if not isinstance(objs, list):
            self.fail(m, f, "missing or not a list", objs)
            return None
        out: List[Tuple[str, str]] = []
        names: Set[str] = set()
        ok = True
        for j, o in enumerate(objs):
            ff = "%s[%d]" % (f, j)
            if not isinstance(o, dict):
                self.fail(m, ff, "not an object", o)
                ok = False
                continue
            name: Any = o.get("name")
            ty: Any = o.get("type")
            if not is_valid_name(name):
                self.fail(m, ff + ".name", "not a valid name", name)
                ok = False
                continue
            if name.lower() in names:
                self.fail(m, ff + ".name", "duplicate object name", name)
                ok = False
                continue
            names.add(name.lower())
            if not isinstance(ty, str) or self.spec.type_of(ty) is None:
                self.fail(m, ff + ".type", "not a declared type", ty)
                ok = False
                continue
            oid = o.get("id")
            if oid is not None and not (_is_int(oid) and 0 <= oid < 2**32):
                self.fail(m, ff + ".id", "not an integer in [0, 2^32)", oid)
            declared = self.spec.type_of(ty)
            assert declared is not None
            out.append((name, declared.name))
        return out if ok else None

    def check_state(self, m: str, f: str, st: Any, objects: List[Tuple[str, str]]) -> bool:
        if not isinstance(st, dict):
            self.fail(m, f, "not an object", st)
            return False
        ok = True
        h = st.get("handle")
        if not isinstance(h, str):
            self.fail(m, f + ".handle", "missing or not a string", h)
            ok = False
        elif len(h.encode("utf-8")) > MAX_HANDLE_BYTES:
            self.fail(m, f + ".handle", "longer than 4 MiB", len(h))
            ok = False
        fp = st.get("fingerprint", None)
        if fp is not None and (not isinstance(fp, str) or not 1 <= len(fp) <= MAX_FINGERPRINT_LEN):
            self.fail(m, f + ".fingerprint", "not a string of 1-128 characters", fp)
        feats = st.get("features")
        if not isinstance(feats, dict):
            self.fail(m, f + ".features", "missing or not an object", feats)
            return False
        by_name = {n.lower(): (n, t) for n, t in objects}
        present: Set[str] = set()
        for oname, row in feats.items():
            fo = "%s.features.%s" % (f, oname)
            known = by_name.get(str(oname).lower())
            if known is None:
                self.fail(m, fo, "not an object of the task")
                ok = False
                continue
            present.add(known[0].lower())
            ty = self.spec.type_of(known[1])
            assert ty is not None
            if not isinstance(row, dict):
                self.fail(m, fo, "not an object", row)
                ok = False
                continue
            declared = {n.lower(): vis for n, vis in ty.features}
            for fname, v in row.items():
                if str(fname).lower() not in declared:
                    self.warn(m, "%s.%s" % (fo, fname), "not a feature of type %s (vispred ignores it)" % ty.name)
                elif not _is_num(v):
                    self.fail(m, "%s.%s" % (fo, fname), "not a finite number", v)
                    ok = False
            have = {str(k).lower() for k in row}
            missing = [n for n, vis in ty.features if vis and n.lower() not in have]
            if missing:
                self.fail(m, fo, "visible features missing: %s" % ", ".join(missing))
                ok = False
        for n, t in objects:
            ty = self.spec.type_of(t)
            if ty is not None and n.lower() not in present and any(vis for _, vis in ty.features):
                self.fail(m, "%s.features.%s" % (f, n), "missing (the object's visible features must be there)")
                ok = False
        return ok

    def check_atoms(
        self,
        m: str,
        f: str,
        atoms: Any,
        objects: List[Tuple[str, str]],
        preds: Mapping[str, Tuple[str, Any]],
        what: str,
    ) -> bool:
        """Atoms over ``preds`` (lower name -> (name, param types or arity))."""
        if not isinstance(atoms, list):
            self.fail(m, f, "missing or not a list", atoms)
            return False
        by_name = {n.lower(): t for n, t in objects}
        ok = True
        for i, a in enumerate(atoms):
            fa = "%s[%d]" % (f, i)
            if not isinstance(a, dict):
                self.fail(m, fa, "not an atom object", a)
                ok = False
                continue
            p = a.get("predicate")
            args = a.get("args")
            known = preds.get(p.lower()) if isinstance(p, str) else None
            if known is None:
                self.fail(m, fa + ".predicate", "not one of the %s" % what, p)
                ok = False
                continue
            if not isinstance(args, list) or not all(isinstance(x, str) for x in args):
                self.fail(m, fa + ".args", "not a list of object names", args)
                ok = False
                continue
            params = known[1]
            arity = params if isinstance(params, int) else len(params)
            if len(args) != arity:
                self.fail(m, fa + ".args", "%s takes %d arguments" % (known[0], arity), args)
                ok = False
                continue
            for j, x in enumerate(args):
                t = by_name.get(x.lower())
                if t is None:
                    self.fail(m, "%s.args[%d]" % (fa, j), "not an object of the task", x)
                    ok = False
                elif not isinstance(params, int) and not self.spec.is_a(t, params[j]):
                    self.fail(m, "%s.args[%d]" % (fa, j), "%s is a %s, not a %s" % (x, t, params[j]))
                    ok = False
        return ok

    def check_task(self, m: str, f: str, t: Any) -> Optional[_Task]:
        if not isinstance(t, dict):
            self.fail(m, f, "not an object", t)
            return None
        objects = self.check_objects(m, f + ".objects", t.get("objects"))
        if objects is None:
            return None
        self.check_state(m, f + ".state", t.get("state"), objects)
        goal_ok = self.check_atoms(m, f + ".goal", t.get("goal"), objects, self.spec.goal_preds, "goal predicates")
        sv = t.get("solvable", True)
        if sv is not None and not isinstance(sv, bool):
            self.fail(m, f + ".solvable", "not a boolean", sv)
        st = t.get("state")
        if not isinstance(st, dict) or not isinstance(st.get("handle"), str):
            return None
        # Usable for the later checks even when features are wrong (already reported).
        return _Task(objects, st, t["goal"] if goal_ok else [])

    # -- the checks ----------------------------------------------------------------------------

    def run(self) -> None:
        try:
            self._run()
        except _GiveUp as e:
            if not e.reported:
                self.fail("(checker)", "child", "giving up: the child could not be (re)started and described")
        finally:
            self._drop_child()

    def _run(self) -> None:
        params = {"protocol": PROTOCOL_VERSION, "settings": self.settings}
        d = self.expect_result("describe", params)
        if d is None or not self.check_describe(d):
            return
        self.describe_result = d
        tasks = self.run_tasks()
        explored = self.run_execute(tasks)
        # Rendered and asked about: a task start, two states skills led to, the other starts.
        states = [(t, t.state) for t in tasks[:1]] + explored[:2] + [(t, t.state) for t in tasks[1:]]
        self.run_render(states)
        self.run_goal_holds(states)
        self.run_classify_given(states)
        self.run_perceive(states)
        self.run_invalid(tasks)
        self.run_restart(tasks)

    def run_tasks(self) -> List[_Task]:
        m = "tasks"
        samples: List[_Task] = []
        first: Dict[str, str] = {}
        for split in ("train", "test"):
            for seed in SEEDS:
                where = "(split %s, n %d, seed %d)" % (split, N_TASKS, seed)
                r = self.expect_result(m, {"split": split, "n": N_TASKS, "seed": seed}, where)
                if r is None:
                    continue
                if not isinstance(r, dict) or not isinstance(r.get("tasks"), list):
                    self.fail(m, "tasks", "missing or not a list %s" % where, r)
                    continue
                ts = r["tasks"]
                if len(ts) != N_TASKS:
                    self.fail(m, "tasks", "expected exactly n = %d tasks %s" % (N_TASKS, where), len(ts))
                checked = [self.check_task(m, "tasks[%d]" % i, t) for i, t in enumerate(ts)]
                if seed == SEEDS[0]:
                    first[split] = _canon(ts)
                    self.first_tasks[(split, seed)] = _canon(ts)
                if seed in SEEDS[:2] and checked and checked[0] is not None:
                    samples.append(checked[0])
                again = self.expect_result(m, {"split": split, "n": N_TASKS, "seed": seed}, where)
                if isinstance(again, dict) and _canon(again.get("tasks")) != _canon(ts):
                    self.fail(m, "tasks", "not deterministic: the same call %s gave different tasks" % where)
                pre = self.expect_result(m, {"split": split, "n": K_PREFIX, "seed": seed}, where)
                if isinstance(pre, dict) and isinstance(pre.get("tasks"), list):
                    if _canon(pre["tasks"]) != _canon(ts[:K_PREFIX]):
                        self.fail(
                            m,
                            "tasks",
                            "the %d tasks of n = %d are not the first %d of n = %d %s"
                            % (K_PREFIX, K_PREFIX, K_PREFIX, N_TASKS, where),
                        )
        if "train" in first and "test" in first and first["train"] == first["test"]:
            self.warn(m, "tasks", "train and test tasks of seed %d are the same" % SEEDS[0])
        zero = self.expect_result(m, {"split": "train", "n": 0, "seed": SEEDS[0]}, "(n 0)")
        if isinstance(zero, dict) and zero.get("tasks") != []:
            self.fail(m, "tasks", "n = 0 should give no tasks", zero.get("tasks"))
        return samples

    def _arg_tuples(self, task: _Task, params: List[str]) -> List[List[str]]:
        pools = [[n for n, t in task.objects if self.spec.is_a(t, p)] for p in params]
        if any(not p for p in pools):
            return []
        total = 1
        for p in pools:
            total *= len(p)
        if total <= MAX_TUPLES_PER_SKILL:
            return [list(x) for x in itertools.product(*pools)]
        picks: List[List[str]] = []
        for k in range(MAX_TUPLES_PER_SKILL):
            idx = (k * total) // MAX_TUPLES_PER_SKILL + (k % 2)
            idx = min(idx, total - 1)
            combo: List[str] = []
            for p in reversed(pools):
                combo.append(p[idx % len(p)])
                idx //= len(p)
            picks.append(list(reversed(combo)))
        return picks

    def check_execute_result(self, f: str, r: Any, task: _Task) -> Optional[Dict[str, Any]]:
        m = "execute"
        if not isinstance(r, dict) or not isinstance(r.get("success"), bool):
            self.fail(m, f + "success", "missing or not a boolean", r)
            return None
        if r["success"]:
            if self.check_state(m, f + "state", r.get("state"), task.objects):
                st = r["state"]
                assert isinstance(st, dict)
                return st
            return None
        if not isinstance(r.get("reason"), str):
            self.fail(m, f + "reason", "a failed skill's reason is missing or not a string", r.get("reason"))
        return None

    def run_execute(self, tasks: List[_Task]) -> List[Tuple[_Task, Dict[str, Any]]]:
        m = "execute"
        explored: List[Tuple[_Task, Dict[str, Any]]] = []
        successes = 0
        repeated_ok = repeated_fail = False
        for task in tasks[:2]:
            frontier = [task.state]
            seen = {task.state["handle"]}
            visited = 0
            while frontier and visited < MAX_STATES_PER_TASK:
                st = frontier.pop(0)
                visited += 1
                for sname, params in self.spec.skills:
                    for args in self._arg_tuples(task, params):
                        p = {"state": st["handle"], "skill": {"name": sname, "args": args}}
                        where = "(%s%s)" % (sname, tuple(args))
                        r = self.expect_result(m, p, where)
                        if r is None:
                            continue
                        new = self.check_execute_result("", r, task)
                        if len(self.handle_calls) < 2:
                            self.handle_calls.append((p, _canon(r)))
                        ok = isinstance(r, dict) and r.get("success") is True
                        if (ok and not repeated_ok) or (not ok and not repeated_fail):
                            again = self.expect_result(m, p, where)
                            if again is not None and _canon(again) != _canon(r):
                                self.fail(m, "result", "not deterministic: the same call %s gave a different result" % where)
                            if ok:
                                repeated_ok = True
                            else:
                                repeated_fail = True
                        if ok:
                            successes += 1
                        if new is not None:
                            if new["handle"] not in seen:
                                seen.add(new["handle"])
                                frontier.append(new)
                                explored.append((task, new))
        if tasks and self.spec.skills and successes == 0 and m not in self.dead_methods:
            self.warn(m, "success", "no skill call succeeded from the tasks' initial states")
        return explored

    def check_render(self, f: str, r: Any, task: _Task) -> None:
        m = "render"
        if not isinstance(r, dict):
            self.fail(m, f + "result", "not an object", r)
            return
        w: Any = r.get("width")
        h: Any = r.get("height")
        if not _is_int(w) or w <= 0 or not _is_int(h) or h <= 0:
            self.fail(m, f + "width", "width and height must be positive integers", [w, h])
            return
        n = len(task.objects)
        names = {o.lower() for o, _ in task.objects}
        img = r.get("image")
        if not isinstance(img, str):
            self.fail(m, f + "image", "missing or not a string", img)
        else:
            try:
                png = read_png(unb64(img))
                if png.bit_depth != 8 or png.color_type not in (2, 6):
                    self.fail(m, f + "image", "not an 8-bit RGB or RGBA PNG", "colour type %d, %d bits" % (png.color_type, png.bit_depth))
                elif (png.width, png.height) != (w, h):
                    self.fail(m, f + "image", "size differs from width x height (%d x %d)" % (w, h), "%d x %d" % (png.width, png.height))
            except ValueError as e:
                self.fail(m, f + "image", "not a base64 PNG: %s" % e)
        counts: Optional[List[int]] = None
        mask = r.get("mask")
        if mask is not None:
            if not isinstance(mask, str):
                self.fail(m, f + "mask", "not a string", mask)
            else:
                try:
                    png = read_png(unb64(mask))
                    if png.color_type != 0:
                        self.fail(m, f + "mask", "not a grayscale PNG", "colour type %d" % png.color_type)
                    elif (png.width, png.height) != (w, h):
                        self.fail(m, f + "mask", "size differs from width x height (%d x %d)" % (w, h), "%d x %d" % (png.width, png.height))
                    else:
                        vals = png.values()
                        top = max(vals)
                        if top > n:
                            self.fail(m, f + "mask", "a value is more than the task's %d objects" % n, top)
                        else:
                            counts = [0] * (n + 1)
                            for v in vals:
                                counts[v] += 1
                            if sum(counts[1:]) == 0:
                                self.warn(m, f + "mask", "no object is in view")
                except ValueError as e:
                    self.fail(m, f + "mask", "not a base64 PNG: %s" % e)
        boxes = r.get("boxes")
        if boxes is not None:
            if not isinstance(boxes, dict):
                self.fail(m, f + "boxes", "not an object", boxes)
            else:
                for k, b in boxes.items():
                    if k.lower() not in names:
                        self.fail(m, "%sboxes.%s" % (f, k), "not an object of the task")
                    elif not (isinstance(b, list) and len(b) == 4 and all(_is_int(x) and 0 <= x < 2**32 for x in b)):
                        self.fail(m, "%sboxes.%s" % (f, k), "not [left, lower, right, upper] pixels (non-negative integers)", b)
                    elif b[0] > b[2] or b[1] > b[3]:
                        self.fail(m, "%sboxes.%s" % (f, k), "left > right or lower > upper", b)
        if mask is None and boxes is None:
            self.warn(m, f + "mask", "neither mask nor boxes: no object is in view")
        cov = r.get("coverage")
        if cov is not None:
            if not isinstance(cov, dict):
                self.fail(m, f + "coverage", "not an object", cov)
            else:
                order = [o.lower() for o, _ in task.objects]
                for k, c in cov.items():
                    fk = "%scoverage.%s" % (f, k)
                    if k.lower() not in names:
                        self.fail(m, fk, "not an object of the task")
                        continue
                    if not isinstance(c, dict) or not all(_is_int(c.get(x)) and c[x] >= 0 for x in ("visible", "unoccluded")):
                        self.fail(m, fk, "not {visible, unoccluded} non-negative integers", c)
                        continue
                    if c["visible"] > c["unoccluded"]:
                        self.warn(m, fk, "more pixels visible than unoccluded", c)
                    if counts is not None and c["visible"] != counts[order.index(k.lower()) + 1]:
                        self.warn(m, fk + ".visible", "differs from the object's mask pixels (%d)" % counts[order.index(k.lower()) + 1], c["visible"])
        lo = r.get("label_offsets")
        if lo is not None:
            if not isinstance(lo, dict):
                self.fail(m, f + "label_offsets", "not an object", lo)
            else:
                for k, v in lo.items():
                    if k.lower() not in names:
                        self.fail(m, "%slabel_offsets.%s" % (f, k), "not an object of the task")
                    elif not _is_int(v) or not -(2**31) <= v < 2**31:
                        self.fail(m, "%slabel_offsets.%s" % (f, k), "not an integer", v)

    def run_render(self, states: List[Tuple[_Task, Dict[str, Any]]]) -> None:
        m = "render"
        for i, (task, st) in enumerate(states[:3]):
            r = self.call(m, {"state": st["handle"]})
            if r is None:
                return
            if r.error is not None:
                if r.error.get("code") == METHOD_NOT_FOUND and i == 0:
                    return  # render not offered
                self.fail(m, "error", "unexpected error %s" % r.error.get("code"), r.error.get("message"))
                continue
            self.renders = True
            self.check_render("", r.result, task)
            if i == 0:
                again = self.expect_result(m, {"state": st["handle"]})
                if again is not None and _canon(again) != _canon(r.result):
                    self.fail(m, "result", "not deterministic: rendering the same state twice differs")

    def run_goal_holds(self, states: List[Tuple[_Task, Dict[str, Any]]]) -> None:
        m = "goal_holds"
        for task, st in states[:4]:
            r = self.expect_result(m, {"state": st["handle"], "goal": task.goal})
            if r is None:
                continue
            if not isinstance(r, dict) or not isinstance(r.get("holds"), bool):
                self.fail(m, "holds", "missing or not a boolean", r)
        if states:
            r = self.expect_result(m, {"state": states[0][1]["handle"], "goal": []}, "(empty goal)")
            if isinstance(r, dict) and r.get("holds") is False:
                self.warn(m, "holds", "an empty goal should hold", False)

    def run_classify_given(self, states: List[Tuple[_Task, Dict[str, Any]]]) -> None:
        m = "classify_given"
        given = self.spec.given
        names = [v[0] for v in given.values()]
        for task, st in states[:4]:
            if names:
                r = self.expect_result(m, {"state": st["handle"], "predicates": names})
                if r is not None:
                    if not isinstance(r, dict):
                        self.fail(m, "result", "not an object", r)
                    else:
                        self.check_atoms(m, "atoms", r.get("atoms"), task.objects, given, "requested predicates")
                if len(names) > 1:
                    r = self.expect_result(m, {"state": st["handle"], "predicates": names[:1]})
                    if isinstance(r, dict) and isinstance(r.get("atoms"), list):
                        for i, a in enumerate(r["atoms"]):
                            if isinstance(a, dict) and str(a.get("predicate")).lower() != names[0].lower():
                                self.fail(m, "atoms[%d].predicate" % i, "not a requested predicate (asked for %s only)" % names[0], a.get("predicate"))
                                break
        if states:
            r = self.expect_result(m, {"state": states[0][1]["handle"], "predicates": []}, "(no predicates)")
            if r is not None and (not isinstance(r, dict) or r.get("atoms") != []):
                self.fail(m, "atoms", "no predicates asked for should give no atoms", r)

    def run_perceive(self, states: List[Tuple[_Task, Dict[str, Any]]]) -> None:
        m = "perceive"
        if not states:
            return
        if not self.spec.perceive:
            r = self.call(m, {"state": states[0][1]["handle"], "questions": []})
            if r is not None and (r.error is None or r.error.get("code") != METHOD_NOT_FOUND):
                self.fail(m, "error.code", "describe says perceive is not offered: expected error %d" % METHOD_NOT_FOUND, r.error.get("code") if r.error else r.result)
            return
        for task, st in states[:2]:
            objs = [n for n, _ in task.objects]
            qs: List[Dict[str, Any]] = []
            if len(objs) >= 2:
                for a, b in ((objs[0], objs[1]), (objs[-1], objs[0])):
                    qs += [{"relation": rel, "args": [a, b]} for rel in RELATIONS]
            for o in objs[:4]:
                qs += [{"property": p, "args": [o]} for p in PROPERTIES if p != "colour"]
                qs += [{"property": "colour", "colour": c, "args": [o]} for c in COLOURS]
            r = self.expect_result(m, {"state": st["handle"], "questions": qs})
            if r is None:
                continue
            answers = r.get("answers") if isinstance(r, dict) else None
            if not isinstance(answers, list):
                self.fail(m, "answers", "missing or not a list", r)
                continue
            if len(answers) != len(qs):
                self.fail(m, "answers", "expected one answer per question (%d)" % len(qs), len(answers))
                continue
            for i, a in enumerate(answers):
                if isinstance(a, bool):
                    continue
                if isinstance(a, dict) and isinstance(a.get("error"), str):
                    continue
                self.fail(m, "answers[%d]" % i, "not true, false or {\"error\": text}", a)
        r = self.expect_result(m, {"state": states[0][1]["handle"], "questions": []}, "(no questions)")
        if isinstance(r, dict) and r.get("answers") != []:
            self.fail(m, "answers", "no questions should give no answers", r.get("answers"))

    def run_invalid(self, tasks: List[_Task]) -> None:
        self.expect_error("vispred_check_no_such_method", {}, METHOD_NOT_FOUND, "an unknown method", label="(unknown method)")
        self.expect_error("tasks", {"split": "validation", "n": 1, "seed": 0}, INVALID_PARAMS, 'split "validation"', "split")
        self.expect_error("tasks", {"split": "train", "n": "four", "seed": 0}, INVALID_PARAMS, 'n "four"', "n")
        self.expect_error("tasks", {"split": "train", "n": 1}, INVALID_PARAMS, "no seed", "seed")
        bad = {"state": GARBAGE_HANDLE}
        skill0 = self.spec.skills[0] if self.spec.skills else None
        if skill0 is not None:
            args0 = self._arg_tuples(tasks[0], skill0[1])[:1] if tasks else []
            a0 = args0[0] if args0 else ["x"] * len(skill0[1])
            self.expect_error("execute", dict(bad, skill={"name": skill0[0], "args": a0}), BAD_STATE, "a garbage handle", "state")
            if tasks:
                h = tasks[0].state["handle"]
                self.expect_error("execute", {"state": 17, "skill": {"name": skill0[0], "args": a0}}, INVALID_PARAMS, "state 17", "state")
                self.expect_error("execute", {"state": h, "skill": {"name": "VispredCheckNoSuchSkill", "args": a0}}, INVALID_PARAMS, "an unknown skill", "skill.name")
                self.expect_error("execute", {"state": h, "skill": {"name": skill0[0], "args": a0 + [a0[0] if a0 else "x"]}}, INVALID_PARAMS, "one argument too many", "skill.args", field_prefix=True)
                if a0:
                    self.expect_error("execute", {"state": h, "skill": {"name": skill0[0], "args": a0[:-1]}}, INVALID_PARAMS, "one argument too few", "skill.args", field_prefix=True)
                    self.expect_error("execute", {"state": h, "skill": {"name": skill0[0], "args": ["vispred_check_nobody"] + a0[1:]}}, INVALID_PARAMS, "an unknown object", "skill.args[0]")
                wrong = self._wrong_type_call(tasks[0])
                if wrong is not None:
                    name, args, i = wrong
                    self.expect_error("execute", {"state": h, "skill": {"name": name, "args": args}}, INVALID_PARAMS, "an object of the wrong type", "skill.args[%d]" % i)
        if self.renders:
            self.expect_error("render", bad, BAD_STATE, "a garbage handle", "state")
        self.expect_error("goal_holds", dict(bad, goal=[]), BAD_STATE, "a garbage handle", "state")
        self.expect_error("classify_given", dict(bad, predicates=[]), BAD_STATE, "a garbage handle", "state")
        if self.spec.perceive:
            self.expect_error("perceive", dict(bad, questions=[]), BAD_STATE, "a garbage handle", "state")
        if tasks:
            h = tasks[0].state["handle"]
            self.expect_error("classify_given", {"state": h, "predicates": ["VispredCheckNoSuchPredicate"]}, INVALID_PARAMS, "a predicate not in initial_model", "predicates[0]")
        # Framing.
        self.expect_error("(not JSON)", None, PARSE_ERROR, "a line that is not JSON", raw=b"this is not JSON {\n", label="(not JSON)")
        rid = self.next_id
        self.next_id += 1
        line = json.dumps({"id": rid, "method": "describe", "params": {"protocol": 1, "settings": self.settings}}) + "\n"
        self.expect_error("(not JSON-RPC)", None, INVALID_REQUEST, 'a request without "jsonrpc"', raw=line.encode(), label="(not JSON-RPC)")
        r = self.call("tasks", {"split": "train", "n": 1, "seed": SEEDS[0]})
        if r is not None and r.error is not None:
            self.fail("tasks", "error", "unexpected error %s after bad requests" % r.error.get("code"), r.error.get("message"))

    def _wrong_type_call(self, task: _Task) -> Optional[Tuple[str, List[str], int]]:
        for name, params in self.spec.skills:
            good = self._arg_tuples(task, params)
            if not good:
                continue
            for i, p in enumerate(params):
                for o, t in task.objects:
                    if not self.spec.is_a(t, p):
                        args = list(good[0])
                        args[i] = o
                        return name, args, i
        return None

    def run_restart(self, tasks: List[_Task]) -> None:
        self._close_child("(exit)")
        # A new child: version and settings errors, then the same answers as the first one.
        saved = self.describe_result
        self.describe_result = None  # no automatic describe on this start
        try:
            self._start()
        finally:
            self.describe_result = saved
        self.expect_error("describe", {"protocol": 99, "settings": self.settings}, UNSUPPORTED_VERSION, "protocol 99")
        bogus = dict(self.settings, vispred_check_no_such_setting="1")
        self.expect_error("describe", {"protocol": PROTOCOL_VERSION, "settings": bogus}, INVALID_PARAMS, "an unknown setting", "settings.vispred_check_no_such_setting")
        d = self.expect_result("describe", {"protocol": PROTOCOL_VERSION, "settings": self.settings}, "(second child)")
        if d is not None and _canon(d) != _canon(saved):
            self.fail("describe", "result", "differs in a restarted child (vispred checks it is the same)")
        for (split, seed), canon in sorted(self.first_tasks.items()):
            r = self.expect_result("tasks", {"split": split, "n": N_TASKS, "seed": seed}, "(second child)")
            if isinstance(r, dict) and _canon(r.get("tasks")) != canon:
                self.fail("tasks", "tasks", "not deterministic: a restarted child gives other tasks (split %s, seed %d)" % (split, seed))
        for p, canon in self.handle_calls:
            r = self.expect_result("execute", p, "(a handle from the first child)")
            if r is not None and _canon(r) != canon:
                self.fail("execute", "state", "a handle from the first child gives another result in a restarted child")
        self._close_child("(exit)")

    def _close_child(self, label: str) -> None:
        child = self.child
        self.child = None
        if child is None:
            return
        if not child.close(EXIT_GRACE):
            self.fail(label, "stdin", "the child did not exit within %g s of end of file on stdin" % EXIT_GRACE)


def check(
    cmd: Sequence[str],
    timeout: Optional[float] = DEFAULT_TIMEOUT,
    settings: Optional[Mapping[str, str]] = None,
) -> List[Problem]:
    """Check the environment started by ``cmd`` (a list of words); every problem found,
    ``WARN`` ones included (``Problem.warning``)."""
    c = _Checker(cmd, timeout, settings or {})
    c.run()
    return c.problems


def check_with_stats(
    cmd: Sequence[str],
    timeout: Optional[float] = DEFAULT_TIMEOUT,
    settings: Optional[Mapping[str, str]] = None,
) -> Tuple[List[Problem], int]:
    """:func:`check`, and the number of calls made."""
    c = _Checker(cmd, timeout, settings or {})
    c.run()
    return c.problems, c.calls


USAGE = """\
usage: python3 -m vispred_env.check [--timeout S] [--set KEY=VALUE]... "CMD ARGS"
       python3 -m vispred_env.check [--timeout S] [--set KEY=VALUE]... -- CMD ARGS...

Checks the environment started by CMD against the protocol (docs/env-protocol.md).
  --timeout S      seconds each call may take (default 30; 0 for none)
  --set KEY=VALUE  an environment setting sent with describe (repeatable)
Exit code: 0 when it conforms, 1 when a FAIL line was printed, 2 for bad usage."""


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    timeout: Optional[float] = DEFAULT_TIMEOUT
    settings: Dict[str, str] = {}
    cmd: List[str] = []
    i = 0
    try:
        while i < len(args):
            a = args[i]
            if a == "--":
                cmd = args[i + 1 :]
                break
            if a in ("-h", "--help"):
                print(USAGE)
                return 0
            if a == "--timeout" or a.startswith("--timeout="):
                v = a.split("=", 1)[1] if "=" in a else args[i + 1]
                i += 1 if "=" in a else 2
                timeout = float(v)
                if timeout < 0 or not math.isfinite(timeout):
                    raise ValueError("--timeout must be 0 or more")
                continue
            if a == "--set" or a.startswith("--set="):
                v = a.split("=", 1)[1] if a.startswith("--set=") else args[i + 1]
                i += 1 if a.startswith("--set=") else 2
                if "=" not in v:
                    raise ValueError("--set needs KEY=VALUE")
                k, val = v.split("=", 1)
                settings[k] = val
                continue
            if a.startswith("-"):
                raise ValueError("unknown option %s" % a)
            rest = args[i:]
            cmd = shlex.split(rest[0]) if len(rest) == 1 else rest
            break
    except IndexError:
        print("vispred_env.check: %s needs a value\n\n%s" % (args[i], USAGE), file=sys.stderr)
        return 2
    except ValueError as e:
        print("vispred_env.check: %s\n\n%s" % (e, USAGE), file=sys.stderr)
        return 2
    if not cmd:
        print(USAGE, file=sys.stderr)
        return 2
    problems, calls = check_with_stats(cmd, timeout if timeout else None, settings)
    fails = [p for p in problems if not p.warning]
    for p in problems:
        print(str(p))
    shown = " ".join(shlex.quote(w) for w in cmd)
    warns = len(problems) - len(fails)
    extra = "; %d warning%s" % (warns, "" if warns == 1 else "s") if warns else ""
    if fails:
        print("vispred_env.check: %s: %d problem%s in %d calls%s" % (shown, len(fails), "" if len(fails) == 1 else "s", calls, extra))
        return 1
    print("vispred_env.check: %s conforms to protocol %d (%d calls%s)" % (shown, PROTOCOL_VERSION, calls, extra))
    return 0


if __name__ == "__main__":
    sys.exit(main())
