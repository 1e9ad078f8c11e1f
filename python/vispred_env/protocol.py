"""Constants of the environment protocol, version 1 (``docs/env-protocol.md``).

Everything here mirrors the document: the version number, the JSON-RPC error codes, the
method names, the visual vocabulary of ``perceive`` and the rule for names. An environment
raises :class:`ProtocolError` to answer a request with a JSON-RPC error.
"""

import re
from typing import Any, Dict, Optional, Sequence, Tuple

__all__ = [
    "PROTOCOL_VERSION",
    "PARSE_ERROR",
    "INVALID_REQUEST",
    "METHOD_NOT_FOUND",
    "INVALID_PARAMS",
    "BAD_STATE",
    "UNSUPPORTED_VERSION",
    "ENV_FAILURE",
    "ERROR_CODES",
    "METHODS",
    "OPTIONAL_METHODS",
    "RELATIONS",
    "PROPERTIES",
    "COLOURS",
    "COLOUR_REFERENCE",
    "nearest_colour",
    "MAX_NAME_LEN",
    "MAX_HANDLE_BYTES",
    "MAX_FINGERPRINT_LEN",
    "BBOX_FEATURES",
    "is_valid_name",
    "ProtocolError",
]

#: The protocol version this package speaks.
PROTOCOL_VERSION = 1

#: The request was not JSON.
PARSE_ERROR = -32700
#: The request is not a JSON-RPC 2.0 request.
INVALID_REQUEST = -32600
#: No such method (also: an optional method the environment does not offer).
METHOD_NOT_FOUND = -32601
#: Invalid parameters (``data.field`` names which).
INVALID_PARAMS = -32602
#: The state handle cannot be restored (``data.field`` is ``state``).
BAD_STATE = -32000
#: The protocol version is not supported.
UNSUPPORTED_VERSION = -32001
#: Any other failure inside the environment.
ENV_FAILURE = -32002

#: Every error code of the protocol with its meaning.
ERROR_CODES: Dict[int, str] = {
    PARSE_ERROR: "the request was not JSON",
    INVALID_REQUEST: "the request is not a JSON-RPC 2.0 request",
    METHOD_NOT_FOUND: "no such method",
    INVALID_PARAMS: "invalid parameters",
    BAD_STATE: "the state handle cannot be restored",
    UNSUPPORTED_VERSION: "the protocol version is not supported",
    ENV_FAILURE: "failure inside the environment",
}

#: The methods of the protocol, in the document's order.
METHODS: Tuple[str, ...] = (
    "describe",
    "tasks",
    "execute",
    "render",
    "goal_holds",
    "classify_given",
    "perceive",
)

#: Methods an environment may decline with ``METHOD_NOT_FOUND``.
OPTIONAL_METHODS: Tuple[str, ...] = ("render", "perceive")

#: Relations of ``perceive`` questions (two object arguments).
RELATIONS: Tuple[str, ...] = (
    "holding",
    "on_top",
    "directly_on_top",
    "inside",
    "covers",
    "touching",
    "next_to",
    "above",
    "below",
    "left_of",
    "right_of",
)

#: Properties of ``perceive`` questions (one object argument); ``colour`` also takes a colour.
PROPERTIES: Tuple[str, ...] = (
    "open",
    "closed",
    "empty",
    "filled",
    "turned_on",
    "turned_off",
    "upright",
    "tilted",
    "clear",
    "on_table",
    "colour",
)

#: The colour names of ``{"property": "colour", "colour": NAME}``.
COLOURS: Tuple[str, ...] = (
    "red",
    "green",
    "blue",
    "yellow",
    "black",
    "white",
    "grey",
    "brown",
    "orange",
)

#: Reference values (RGB in [0, 1]) of the colour names: a drawn colour is called by the
#: nearest one (squared distance). These are the values vispred itself uses
#: (``vispred_core::vocab::Colour::nearest``).
COLOUR_REFERENCE: Dict[str, Tuple[float, float, float]] = {
    "red": (0.9, 0.1, 0.1),
    "green": (0.1, 0.8, 0.1),
    "blue": (0.1, 0.1, 0.9),
    "yellow": (0.95, 0.9, 0.1),
    "black": (0.05, 0.05, 0.05),
    "white": (0.95, 0.95, 0.95),
    "grey": (0.5, 0.5, 0.5),
    "brown": (0.45, 0.25, 0.08),
    "orange": (1.0, 0.55, 0.05),
}


def nearest_colour(rgb: Sequence[int]) -> str:
    """The colour name nearest to an 8-bit RGB value, as vispred would name it."""
    c = [v / 255.0 for v in rgb[:3]]
    best = "grey"
    best_d = float("inf")
    for name in COLOURS:
        ref = COLOUR_REFERENCE[name]
        d = sum((ref[i] - c[i]) ** 2 for i in range(3))
        if d < best_d:
            best, best_d = name, d
    return best


#: The features vispred fills from the mask on every type that declares them.
BBOX_FEATURES: Tuple[str, ...] = ("bbox_left", "bbox_right", "bbox_upper", "bbox_lower")

MAX_NAME_LEN = 64
#: A handle is a string of at most 4 MiB.
MAX_HANDLE_BYTES = 4 * 1024 * 1024
MAX_FINGERPRINT_LEN = 128

_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}\Z")


def is_valid_name(name: Any) -> bool:
    """Whether ``name`` is a valid name of a type, feature, object, skill or predicate:
    a letter, then letters, digits, ``_`` or ``-``, at most 64 characters."""
    return isinstance(name, str) and _NAME_RE.match(name) is not None


class ProtocolError(Exception):
    """Raise this from environment code to answer the request with a JSON-RPC error.

    ``code`` is one of the protocol's error codes, ``message`` a short human-readable text,
    ``field`` (optional) the offending parameter as a path such as ``skill.args[1]``; it is
    sent as ``data.field``.
    """

    def __init__(self, code: int, message: str, field: Optional[str] = None) -> None:
        super().__init__(message)
        self.code = int(code)
        self.message = str(message)
        self.field = field

    def to_error(self) -> Dict[str, Any]:
        """The JSON-RPC ``error`` object."""
        err: Dict[str, Any] = {"code": self.code, "message": self.message}
        if self.field is not None:
            err["data"] = {"field": self.field}
        return err

    def __repr__(self) -> str:
        return "ProtocolError(%d, %r, field=%r)" % (self.code, self.message, self.field)
