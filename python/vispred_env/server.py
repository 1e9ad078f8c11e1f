"""The protocol's server loop: :func:`serve` an :class:`~vispred_env.env.Environment` over
newline-delimited JSON-RPC 2.0 on standard input and output (``docs/env-protocol.md`` §1).

One request line in, exactly one response line out, flushed. The server checks the JSON-RPC
frame and the JSON types of every parameter (``-32700``, ``-32600``, ``-32601``, ``-32602``
with ``data.field``), the protocol version of ``describe`` (``-32001``), and — once it has seen
a ``describe`` result — skill names and argument counts of ``execute`` and the predicate names
of ``classify_given``. An exception the environment raises becomes ``-32002`` with its message;
its traceback goes to standard error.

Standard output carries responses and nothing else: while environment code runs,
``sys.stdout`` points at standard error, and when :func:`serve` owns the process's standard
output it also moves file descriptor 1 to standard error, so that output of C extensions
(``printf`` in a simulator) lands in the log too. Pass the environment's class (or any
factory) instead of an instance to have it constructed under that guard, so that output at
import or construction time is caught as well::

    if __name__ == "__main__":
        serve(MyWorld)
"""

import contextlib
import io
import json
import os
import sys
import traceback
from typing import IO, Any, Callable, Dict, List, Optional, Tuple, Union

from .env import JSON, Environment
from .protocol import (
    ENV_FAILURE,
    INVALID_PARAMS,
    INVALID_REQUEST,
    METHOD_NOT_FOUND,
    PARSE_ERROR,
    PROTOCOL_VERSION,
    UNSUPPORTED_VERSION,
    ProtocolError,
)

__all__ = ["serve", "Dispatcher", "pddl_predicates"]

EnvSource = Union[Environment, Callable[[], Environment]]


def _reject_constant(name: str) -> Any:
    raise ValueError("%s is not JSON" % name)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _bad(message: str, field: str) -> ProtocolError:
    return ProtocolError(INVALID_PARAMS, message, field=field)


def _need_str(params: Dict[str, Any], key: str, field: Optional[str] = None) -> str:
    v = params.get(key)
    if not isinstance(v, str):
        f = field or key
        raise _bad(("%s must be a string" % f) if key in params else ("missing %s" % f), f)
    return v


def _need_list(params: Dict[str, Any], key: str, field: Optional[str] = None) -> List[Any]:
    v = params.get(key)
    if not isinstance(v, list):
        f = field or key
        raise _bad(("%s must be a list" % f) if key in params else ("missing %s" % f), f)
    return v


def _str_list(values: List[Any], field: str) -> List[str]:
    for i, v in enumerate(values):
        if not isinstance(v, str):
            raise _bad("%s[%d] must be a string" % (field, i), "%s[%d]" % (field, i))
    return list(values)


def pddl_predicates(text: Optional[str]) -> Dict[str, int]:
    """The predicates a PDDL domain declares in ``(:predicates ...)``, with their arity.
    A small reader (comments, nesting and ``- type`` lists); empty when there is none."""
    if not text:
        return {}
    # Drop comments (``;`` to end of line), then tokenise parentheses and words.
    lines = [ln.split(";", 1)[0] for ln in text.splitlines()]
    tokens = " ".join(lines).replace("(", " ( ").replace(")", " ) ").split()
    out: Dict[str, int] = {}
    i = 0
    n = len(tokens)
    while i < n:
        if tokens[i] == "(" and i + 1 < n and tokens[i + 1].lower() == ":predicates":
            i += 2
            while i < n and tokens[i] != ")":
                if tokens[i] != "(":
                    i += 1
                    continue
                j = i + 1
                words: List[str] = []
                while j < n and tokens[j] != ")":
                    words.append(tokens[j])
                    j += 1
                if words:
                    arity = sum(1 for w in words[1:] if w.startswith("?"))
                    out[words[0]] = arity
                i = j + 1
            break
        i += 1
    return out


class Dispatcher:
    """Turns one request line into one response line for an environment (no I/O: the loop
    of :func:`serve` reads and writes). Useful in tests."""

    def __init__(self, env: Environment, log: Optional[IO[str]] = None) -> None:
        self.env = env
        self.log = log
        self.described: Optional[Dict[str, JSON]] = None
        self._skills: Dict[str, Tuple[str, int]] = {}
        self._given: Dict[str, str] = {}
        self._handlers: Dict[str, Callable[[Dict[str, Any]], JSON]] = {
            "describe": self._describe,
            "tasks": self._tasks,
            "execute": self._execute,
            "render": self._render,
            "goal_holds": self._goal_holds,
            "classify_given": self._classify_given,
            "perceive": self._perceive,
        }

    def _log(self) -> IO[str]:
        return self.log if self.log is not None else sys.stderr

    # -- framing ---------------------------------------------------------------------------

    @staticmethod
    def _error(rid: Any, code: int, message: str, field: Optional[str] = None) -> Dict[str, JSON]:
        err: Dict[str, JSON] = {"code": code, "message": message}
        if field is not None:
            err["data"] = {"field": field}
        return {"jsonrpc": "2.0", "id": rid, "error": err}

    def handle_line(self, line: Union[str, bytes]) -> str:
        """The response (one line of JSON, without the newline) to one request line."""
        response = self.handle(line)
        try:
            return json.dumps(response, allow_nan=False, separators=(",", ":"))
        except (TypeError, ValueError) as e:
            print("vispred_env: the environment's result is not JSON: %s" % e, file=self._log())
            fallback = self._error(
                response.get("id"), ENV_FAILURE, "the environment's result is not JSON: %s" % e
            )
            return json.dumps(fallback, separators=(",", ":"))

    def handle(self, line: Union[str, bytes]) -> Dict[str, JSON]:
        """The response object to one request line."""
        if isinstance(line, bytes):
            try:
                line = line.decode("utf-8")
            except UnicodeDecodeError as e:
                return self._error(None, PARSE_ERROR, "the request is not UTF-8: %s" % e)
        try:
            msg = json.loads(line, parse_constant=_reject_constant)
        except ValueError as e:
            return self._error(None, PARSE_ERROR, "the request is not JSON: %s" % e)
        if not isinstance(msg, dict):
            return self._error(None, INVALID_REQUEST, "a request is a JSON object")
        rid = msg.get("id")
        echo = rid if (_is_int(rid) or isinstance(rid, str)) else None
        if msg.get("jsonrpc") != "2.0":
            return self._error(echo, INVALID_REQUEST, 'the request\'s "jsonrpc" must be "2.0"')
        if not _is_int(rid):
            return self._error(echo, INVALID_REQUEST, 'the request\'s "id" must be an integer')
        method = msg.get("method")
        if not isinstance(method, str):
            return self._error(rid, INVALID_REQUEST, 'the request\'s "method" must be a string')
        params = msg.get("params", {})
        if params is None:
            params = {}
        handler = self._handlers.get(method)
        if handler is None:
            return self._error(rid, METHOD_NOT_FOUND, "no method %r" % method)
        if not isinstance(params, dict):
            return self._error(rid, INVALID_PARAMS, "params must be an object", "params")
        log = self._log()
        try:
            with contextlib.redirect_stdout(log):
                result = handler(params)
        except ProtocolError as e:
            return self._error(rid, e.code, e.message, e.field)
        except Exception as e:  # the environment's own failure
            traceback.print_exc(file=log)
            return self._error(rid, ENV_FAILURE, "%s: %s" % (type(e).__name__, e))
        finally:
            try:
                log.flush()
            except Exception:
                pass
        return {"jsonrpc": "2.0", "id": rid, "result": result}

    # -- methods ---------------------------------------------------------------------------

    def _remember(self, d: Dict[str, JSON]) -> None:
        self.described = d
        skills: Dict[str, Tuple[str, int]] = {}
        for s in d.get("skills") or []:
            if isinstance(s, dict) and isinstance(s.get("name"), str) and isinstance(s.get("params"), list):
                skills[s["name"].lower()] = (s["name"], len(s["params"]))
        self._skills = skills
        model = d.get("initial_model")
        self._given = {k.lower(): k for k in pddl_predicates(model if isinstance(model, str) else None)}

    def _ensure_described(self) -> None:
        if self.described is None:
            # A call before describe: learn the skills from the default settings' description.
            try:
                d = self.env.describe({})
            except Exception:
                return
            if isinstance(d, dict):
                self._remember(d)

    def _describe(self, params: Dict[str, Any]) -> JSON:
        if "protocol" not in params:
            raise _bad("missing protocol", "protocol")
        version = params["protocol"]
        if not _is_int(version):
            raise _bad("protocol must be an integer", "protocol")
        if version != PROTOCOL_VERSION:
            raise ProtocolError(
                UNSUPPORTED_VERSION,
                "protocol %d is not supported; this environment speaks %d" % (version, PROTOCOL_VERSION),
                field="protocol",
            )
        settings = params.get("settings", {})
        if settings is None:
            settings = {}
        if not isinstance(settings, dict):
            raise _bad("settings must be an object", "settings")
        for k, v in settings.items():
            if not isinstance(v, str):
                raise _bad("setting %s must be text" % k, "settings.%s" % k)
        d = self.env.describe(dict(settings))
        if not isinstance(d, dict):
            raise TypeError("describe returned %s, not a dict" % type(d).__name__)
        d.setdefault("protocol", PROTOCOL_VERSION)
        self._remember(d)
        return d

    def _tasks(self, params: Dict[str, Any]) -> JSON:
        split = params.get("split")
        if split not in ("train", "test"):
            raise _bad('split must be "train" or "test"', "split")
        n: Any = params.get("n")
        if not _is_int(n) or n < 0:
            raise _bad("n must be a non-negative integer", "n")
        seed: Any = params.get("seed")
        if not _is_int(seed):
            raise _bad("seed must be an integer", "seed")
        tasks = self.env.tasks(split, n, seed)
        if not isinstance(tasks, list):
            raise TypeError("tasks returned %s, not a list" % type(tasks).__name__)
        if len(tasks) != n:
            raise ValueError("tasks returned %d tasks for n = %d" % (len(tasks), n))
        return {"tasks": tasks}

    def _execute(self, params: Dict[str, Any]) -> JSON:
        handle = _need_str(params, "state")
        sk = params.get("skill")
        if not isinstance(sk, dict):
            raise _bad("skill must be an object" if "skill" in params else "missing skill", "skill")
        name = _need_str(sk, "name", "skill.name")
        args = _str_list(_need_list(sk, "args", "skill.args"), "skill.args")
        self._ensure_described()
        if self.described is not None:
            known = self._skills.get(name.lower())
            if known is None:
                raise _bad("no skill named %r" % name, "skill.name")
            name, arity = known
            if len(args) != arity:
                raise _bad("%s takes %d arguments, got %d" % (name, arity, len(args)), "skill.args")
        result = self.env.execute(handle, name, args)
        if not isinstance(result, dict) or not isinstance(result.get("success"), bool):
            raise TypeError("execute must return success(state) or failure(reason), got %r" % (result,))
        return result

    def _render(self, params: Dict[str, Any]) -> JSON:
        handle = _need_str(params, "state")
        result = self.env.render(handle)
        if not isinstance(result, dict):
            raise TypeError("render returned %s, not a dict" % type(result).__name__)
        return result

    def _goal_holds(self, params: Dict[str, Any]) -> JSON:
        handle = _need_str(params, "state")
        goal = _need_list(params, "goal")
        for i, a in enumerate(goal):
            f = "goal[%d]" % i
            if not isinstance(a, dict):
                raise _bad("%s must be an atom object" % f, f)
            _need_str(a, "predicate", f + ".predicate")
            _str_list(_need_list(a, "args", f + ".args"), f + ".args")
        holds = self.env.goal_holds(handle, goal)
        if not isinstance(holds, (bool, int)):
            raise TypeError("goal_holds returned %s, not a bool" % type(holds).__name__)
        return {"holds": bool(holds)}

    def _classify_given(self, params: Dict[str, Any]) -> JSON:
        handle = _need_str(params, "state")
        preds = _str_list(_need_list(params, "predicates"), "predicates")
        self._ensure_described()
        if self.described is not None:
            canon: List[str] = []
            for i, p in enumerate(preds):
                c = self._given.get(p.lower())
                if c is None:
                    raise _bad("%r is not a predicate of initial_model" % p, "predicates[%d]" % i)
                canon.append(c)
            preds = canon
        atoms = self.env.classify_given(handle, preds)
        if not isinstance(atoms, list):
            raise TypeError("classify_given returned %s, not a list" % type(atoms).__name__)
        return {"atoms": atoms}

    def _perceive(self, params: Dict[str, Any]) -> JSON:
        handle = _need_str(params, "state")
        questions = _need_list(params, "questions")
        for i, q in enumerate(questions):
            f = "questions[%d]" % i
            if not isinstance(q, dict):
                raise _bad("%s must be an object" % f, f)
            has_rel = isinstance(q.get("relation"), str)
            has_prop = isinstance(q.get("property"), str)
            if has_rel == has_prop:
                raise _bad("%s needs exactly one of relation and property (strings)" % f, f)
            _str_list(_need_list(q, "args", f + ".args"), f + ".args")
            if has_prop and q["property"] == "colour":
                _need_str(q, "colour", f + ".colour")
        answers = self.env.perceive(handle, questions)
        if not isinstance(answers, list) or len(answers) != len(questions):
            raise TypeError("perceive must return one answer per question")
        return {"answers": answers}


class _LineIO:
    """Reads request lines from and writes response lines to text or binary streams."""

    def __init__(self, stdin: Any, stdout: Any) -> None:
        self._in = getattr(stdin, "buffer", stdin)
        self._out = stdout
        buf = getattr(stdout, "buffer", None)
        if buf is not None:
            self._out, self._binary = buf, True
        else:
            self._binary = not isinstance(stdout, io.TextIOBase)

    def read(self) -> Union[str, bytes]:
        line: Union[str, bytes] = self._in.readline()
        return line

    def write(self, text: str) -> None:
        data = text + "\n"
        if self._binary:
            self._out.write(data.encode("utf-8"))
        else:
            self._out.write(data)
        self._out.flush()


@contextlib.contextmanager
def _guard_fd1(enabled: bool) -> Any:
    """Move file descriptor 1 to standard error; yield a binary stream on the original
    standard output (or ``None`` when not enabled or not possible)."""
    if not enabled:
        yield None
        return
    try:
        sys.stdout.flush()
        fd = sys.__stdout__.fileno() if sys.__stdout__ is not None else -1
        if fd != 1:
            raise OSError("standard output is not file descriptor 1")
        proto = os.dup(1)
        os.dup2(2, 1)
    except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
        yield None
        return
    out = os.fdopen(proto, "wb")
    try:
        yield out
    finally:
        try:
            out.flush()
            sys.stdout.flush()
            os.dup2(proto, 1)
        except OSError:
            pass
        out.close()


def serve(
    env: EnvSource,
    stdin: Optional[IO[Any]] = None,
    stdout: Optional[IO[Any]] = None,
    stderr: Optional[IO[str]] = None,
) -> int:
    """Serve ``env`` (an :class:`Environment`, or a class or factory making one) until end of
    file on ``stdin``; return 0. Defaults: the process's standard streams, in which case file
    descriptor 1 is moved to standard error for the duration (responses still go to the
    original standard output)."""
    own_stdout = stdout is None
    log = stderr if stderr is not None else sys.stderr
    with _guard_fd1(own_stdout) as proto:
        out = proto if proto is not None else (stdout if stdout is not None else sys.stdout)
        lines = _LineIO(stdin if stdin is not None else sys.stdin, out)
        with contextlib.redirect_stdout(log):
            instance = env if isinstance(env, Environment) else env()
        if not isinstance(instance, Environment):
            raise TypeError("serve needs an Environment, got %s" % type(instance).__name__)
        dispatcher = Dispatcher(instance, log)
        try:
            while True:
                try:
                    line = lines.read()
                except KeyboardInterrupt:
                    break
                if not line:
                    break
                if not line.strip():
                    continue  # blank lines carry no request
                response = dispatcher.handle_line(line)
                try:
                    lines.write(response)
                except BrokenPipeError:
                    break
        finally:
            with contextlib.redirect_stdout(log):
                try:
                    instance.close()
                except Exception:
                    traceback.print_exc(file=log)
    return 0
