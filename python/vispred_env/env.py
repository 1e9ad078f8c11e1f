"""The :class:`Environment` base class and builders of the protocol's JSON shapes.

An environment subclasses :class:`Environment`, implements one method per protocol call and
hands an instance (or the class) to :func:`vispred_env.serve`. The server checks the shape of
every request before it calls the environment, so a method receives parameters of the right
JSON types; the meaning (does this object exist? is this handle one of mine?) is the
environment's to check, raising :class:`~vispred_env.protocol.ProtocolError`.

The builders (:func:`obj`, :func:`atom`, :func:`state`, :func:`task`, :func:`success`,
:func:`failure`, :func:`obj_type`, :func:`skill`, :func:`predicate`, :func:`setting`,
:func:`description`) return plain ``dict``/``list`` values in the document's shapes, so an
author need not remember the keys. :func:`encode_handle` and :func:`decode_handle` turn a
JSON-serialisable state into a handle and back.
"""

import abc
import json
import math
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

from .protocol import (
    BAD_STATE,
    INVALID_PARAMS,
    MAX_HANDLE_BYTES,
    METHOD_NOT_FOUND,
    PROTOCOL_VERSION,
    ProtocolError,
)

__all__ = [
    "Environment",
    "JSON",
    "feature",
    "hidden",
    "obj_type",
    "skill",
    "predicate",
    "setting",
    "run_default",
    "description",
    "obj",
    "atom",
    "state",
    "task",
    "success",
    "failure",
    "question",
    "answer_error",
    "encode_handle",
    "decode_handle",
    "bad_state",
    "invalid_params",
    "check_settings",
    "int_setting",
    "resolve_objects",
]

#: A JSON value as :mod:`json` reads it.
JSON = Any


class Environment(abc.ABC):
    """One method per protocol call (``docs/env-protocol.md`` §3).

    ``state`` parameters are the handles this environment returned earlier (strings); decode
    them with :func:`decode_handle` or your own scheme and raise
    ``ProtocolError(BAD_STATE, ..., field="state")`` (see :func:`bad_state`) when one cannot be
    restored. Any other exception becomes error ``-32002`` with its message, and its traceback
    goes to standard error.

    Before ``execute`` reaches the environment the server has checked the skill name and the
    number of arguments against the last ``describe`` result and replaced the name by its
    declared spelling; the objects' existence and types are the environment's to check (see
    :func:`resolve_objects`). Likewise ``classify_given`` receives only predicate names that
    ``initial_model`` declares, in its spelling.
    """

    @abc.abstractmethod
    def describe(self, settings: Dict[str, str]) -> Dict[str, JSON]:
        """§3.1: apply ``settings`` (``--set env.KEY=VALUE``, values as text) and describe the
        world. Build the result with :func:`description`. Reject an unknown key or a bad value
        with ``ProtocolError(INVALID_PARAMS, ..., field="settings.KEY")``."""

    @abc.abstractmethod
    def tasks(self, split: str, n: int, seed: int) -> List[Dict[str, JSON]]:
        """§3.2: exactly ``n`` tasks (built with :func:`task`) of ``split`` (``"train"`` or
        ``"test"``), the same for the same arguments, the first ``k`` equal to the tasks of
        ``n = k``."""

    @abc.abstractmethod
    def execute(self, state: str, skill_name: str, args: List[str]) -> Dict[str, JSON]:
        """§3.3: run a skill; answer :func:`success` with the new state or :func:`failure`
        with a reason (a failed skill is not an error)."""

    def render(self, state: str) -> Dict[str, JSON]:
        """§3.4 (optional): the camera image and mask, see
        :func:`vispred_env.images.render_result`. The default declines (``-32601``)."""
        raise ProtocolError(METHOD_NOT_FOUND, "this environment does not render")

    @abc.abstractmethod
    def goal_holds(self, state: str, goal: List[Dict[str, JSON]]) -> bool:
        """§3.5: whether every atom of ``goal`` holds in the true state."""

    @abc.abstractmethod
    def classify_given(self, state: str, predicates: List[str]) -> List[Dict[str, JSON]]:
        """§3.6: the atoms (built with :func:`atom`) of the given predicates ``predicates``
        that hold in the true state."""

    def perceive(self, state: str, questions: List[Dict[str, JSON]]) -> List[JSON]:
        """§3.7 (optional): one answer per question, ``True``/``False`` or
        :func:`answer_error`. The default declines (``-32601``); an environment that offers it
        also says ``perceive=True`` in :func:`description`."""
        raise ProtocolError(METHOD_NOT_FOUND, "this environment does not offer perceive")

    def close(self) -> None:
        """Called once when standard input ends, before the server returns."""


# --- describe -------------------------------------------------------------------------------


def feature(name: str, visible: bool = True) -> Dict[str, JSON]:
    """A feature of a type: ``{"name": name, "visible": visible}``."""
    return {"name": name, "visible": bool(visible)}


def hidden(name: str) -> Dict[str, JSON]:
    """A hidden feature (vispred replaces its value by 0 before the learner sees it)."""
    return feature(name, False)


def obj_type(
    name: str,
    features: Iterable[Union[str, Dict[str, JSON]]] = (),
    parent: Optional[str] = None,
) -> Dict[str, JSON]:
    """A type. ``features`` lists names (visible features) or :func:`feature` /
    :func:`hidden` values, in the order the learner lists them."""
    feats = [feature(f) if isinstance(f, str) else dict(f) for f in features]
    return {"name": name, "parent": parent, "features": feats}


def skill(name: str, *param_types: str) -> Dict[str, JSON]:
    """A skill with its object parameters' types: ``skill("Pick", "robot", "block")``."""
    return {"name": name, "params": list(param_types)}


def predicate(name: str, *param_types: str) -> Dict[str, JSON]:
    """A goal predicate with its argument types: ``predicate("InBin", "block", "bin")``."""
    return {"name": name, "params": list(param_types)}


def setting(key: str, value: str, doc: str) -> Dict[str, JSON]:
    """One of the environment's settings with its current value (as text) and a one-line doc."""
    return {"key": key, "value": str(value), "doc": doc}


def run_default(key: str, value: str) -> Dict[str, JSON]:
    """A vispred run setting whose default differs for this world."""
    return {"key": key, "value": str(value)}


def description(
    name: str,
    summary: str,
    types: Sequence[Dict[str, JSON]],
    skills: Sequence[Dict[str, JSON]],
    goal_predicates: Sequence[Dict[str, JSON]],
    initial_model: Optional[str] = None,
    settings: Sequence[Dict[str, JSON]] = (),
    run_defaults: Sequence[Dict[str, JSON]] = (),
    max_skill_calls: Optional[int] = None,
    num_tasks: Optional[Mapping[str, int]] = None,
    perceive: bool = False,
) -> Dict[str, JSON]:
    """The result of ``describe`` (§3.1), with ``protocol`` filled in."""
    out: Dict[str, JSON] = {
        "protocol": PROTOCOL_VERSION,
        "name": name,
        "summary": summary,
        "types": [dict(t) for t in types],
        "skills": [dict(s) for s in skills],
        "goal_predicates": [dict(p) for p in goal_predicates],
        "initial_model": initial_model,
        "settings": [dict(s) for s in settings],
        "run_defaults": [dict(r) for r in run_defaults],
        "max_skill_calls": max_skill_calls,
        "perceive": bool(perceive),
    }
    if num_tasks is not None:
        out["num_tasks"] = {"train": int(num_tasks["train"]), "test": int(num_tasks["test"])}
    return out


# --- values used everywhere -----------------------------------------------------------------


def obj(name: str, type: str, id: Optional[int] = None) -> Dict[str, JSON]:
    """An object of a task: ``{"name", "type"}`` and ``id`` when given (default on vispred's
    side: the object's position in the task's list)."""
    o: Dict[str, JSON] = {"name": name, "type": type}
    if id is not None:
        o["id"] = int(id)
    return o


def atom(pred: str, *args: str) -> Dict[str, JSON]:
    """An atom: ``atom("On", "block0", "block1")``."""
    return {"predicate": pred, "args": list(args)}


def state(
    handle: str,
    features: Mapping[str, Mapping[str, float]],
    fingerprint: Optional[str] = None,
) -> Dict[str, JSON]:
    """A state: its handle, per object per feature a finite number, and an optional
    fingerprint (1-128 characters; default on vispred's side: a hash of the handle)."""
    feats: Dict[str, Dict[str, float]] = {}
    for o, fs in features.items():
        row: Dict[str, float] = {}
        for k, v in fs.items():
            x = float(v)
            if not math.isfinite(x):
                raise ValueError("feature %s.%s is not finite: %r" % (o, k, v))
            row[k] = x
        feats[o] = row
    s: Dict[str, JSON] = {"handle": handle, "features": feats}
    if fingerprint is not None:
        s["fingerprint"] = fingerprint
    return s


def task(
    objects: Sequence[Dict[str, JSON]],
    state: Dict[str, JSON],
    goal: Sequence[Dict[str, JSON]],
    solvable: bool = True,
) -> Dict[str, JSON]:
    """A task: every object in a fixed order, the initial state, the goal atoms."""
    return {
        "objects": [dict(o) for o in objects],
        "state": state,
        "goal": [dict(a) for a in goal],
        "solvable": bool(solvable),
    }


def success(state: Dict[str, JSON]) -> Dict[str, JSON]:
    """The result of a skill that succeeded: the state after it."""
    return {"success": True, "state": state}


def failure(reason: str) -> Dict[str, JSON]:
    """The result of a skill that failed; the world is as it was before the call."""
    return {"success": False, "reason": str(reason)}


def question(kind: str, name: str, *args: str, colour: Optional[str] = None) -> Dict[str, JSON]:
    """A ``perceive`` question: ``question("relation", "inside", "a", "b")`` or
    ``question("property", "colour", "a", colour="red")``."""
    if kind not in ("relation", "property"):
        raise ValueError("kind must be 'relation' or 'property'")
    q: Dict[str, JSON] = {kind: name, "args": list(args)}
    if colour is not None:
        q["colour"] = colour
    return q


def answer_error(message: str) -> Dict[str, JSON]:
    """The answer to a question the environment cannot judge."""
    return {"error": str(message)}


# --- handles --------------------------------------------------------------------------------


def encode_handle(data: JSON) -> str:
    """A handle that *is* the state: ``data`` as compact JSON with sorted keys, so equal data
    give equal handles (and equal default fingerprints). NaN and infinities are refused."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)
    if len(text) > MAX_HANDLE_BYTES:
        raise ValueError("the state serialises to %d bytes, more than a handle's 4 MiB" % len(text))
    return text


def bad_state(message: str = "the state handle cannot be restored") -> ProtocolError:
    """The error for a handle that cannot be restored (raise it)."""
    return ProtocolError(BAD_STATE, message, field="state")


def invalid_params(message: str, field: str) -> ProtocolError:
    """An ``-32602`` error naming the offending parameter (raise it)."""
    return ProtocolError(INVALID_PARAMS, message, field=field)


def decode_handle(handle: str, expect: type = dict) -> JSON:
    """Read back a handle made by :func:`encode_handle`. Raises
    ``ProtocolError(BAD_STATE, field="state")`` when it is not JSON or not of type ``expect``
    (``object`` accepts anything); the caller should check the content further the same way."""
    if not isinstance(handle, str):
        raise bad_state("the state handle is not a string")
    try:
        data = json.loads(handle)
    except ValueError:
        raise bad_state("the state handle is not one of this environment's handles") from None
    if not isinstance(data, expect):
        raise bad_state("the state handle is not one of this environment's handles")
    return data


# --- settings and arguments -----------------------------------------------------------------


def check_settings(given: Mapping[str, str], known: Iterable[str]) -> None:
    """Reject a setting key not among ``known`` with ``-32602``, ``field="settings.KEY"``."""
    keys = set(known)
    for key in given:
        if key not in keys:
            raise invalid_params(
                "unknown setting %r (known: %s)" % (key, ", ".join(sorted(keys)) or "none"),
                "settings.%s" % key,
            )


def int_setting(key: str, value: str, lo: Optional[int] = None, hi: Optional[int] = None) -> int:
    """``value`` as an integer in ``[lo, hi]``, else ``-32602`` with ``field="settings.KEY"``."""
    try:
        n = int(str(value).strip())
    except ValueError:
        raise invalid_params("setting %s: %r is not an integer" % (key, value), "settings.%s" % key) from None
    if (lo is not None and n < lo) or (hi is not None and n > hi):
        raise invalid_params(
            "setting %s: %d is outside [%s, %s]" % (key, n, lo, hi), "settings.%s" % key
        )
    return n


def resolve_objects(
    names: Sequence[str],
    param_types: Sequence[str],
    objects: Sequence[Mapping[str, JSON]],
    field: str = "skill.args",
    parents: Optional[Mapping[str, Optional[str]]] = None,
) -> List[str]:
    """Check call arguments against a task's objects: the count must match ``param_types``
    and each name must be an object (compared case-insensitively) whose type is the
    parameter's type or a descendant of it (``parents`` maps a type to its parent). Returns
    the objects' names in their own spelling; raises ``-32602`` with ``field`` (``FIELD`` for
    a wrong count, ``FIELD[i]`` for a bad argument)."""
    if len(names) != len(param_types):
        raise invalid_params(
            "expected %d arguments, got %d" % (len(param_types), len(names)), field
        )
    by_name = {str(o["name"]).lower(): o for o in objects}
    out: List[str] = []
    for i, (n, want) in enumerate(zip(names, param_types)):
        o = by_name.get(str(n).lower())
        if o is None:
            raise invalid_params("no object named %r" % (n,), "%s[%d]" % (field, i))
        t: Optional[str] = str(o["type"])
        ok = False
        seen = 0
        while t is not None and seen < 64:
            if t.lower() == want.lower():
                ok = True
                break
            t = parents.get(t) if parents else None
            seen += 1
        if not ok:
            raise invalid_params(
                "%s is a %s, not a %s" % (o["name"], o["type"], want), "%s[%d]" % (field, i)
            )
        out.append(str(o["name"]))
    return out
