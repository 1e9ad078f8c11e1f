"""vispred-env: write environments for vispred's "bring your own environment" protocol
(``docs/env-protocol.md``, version 1) in Python, with the standard library only.

- :class:`Environment` and the builders in :mod:`vispred_env.env` (``obj``, ``atom``,
  ``state``, ``success``, ``failure``, ``description`` ...), handles (``encode_handle`` /
  ``decode_handle``), :class:`ProtocolError`;
- :func:`serve`, the JSON-RPC loop on standard input and output;
- :mod:`vispred_env.images`: PNG writing and reading, a :class:`Canvas` with an object mask,
  ``render_result``;
- :mod:`vispred_env.check` (``python3 -m vispred_env.check CMD``): a conformance checker
  (``from vispred_env.check import check`` in Python);
- :mod:`vispred_env.examples.jars`: the example world and template.
"""

from .env import (
    JSON,
    Environment,
    answer_error,
    atom,
    bad_state,
    check_settings,
    decode_handle,
    description,
    encode_handle,
    failure,
    feature,
    hidden,
    int_setting,
    invalid_params,
    obj,
    obj_type,
    predicate,
    question,
    resolve_objects,
    run_default,
    setting,
    skill,
    state,
    success,
    task,
)
from .images import Canvas, b64, png_gray8, png_gray16, png_rgb, png_rgba, read_png, render_result, unb64
from .protocol import (
    BAD_STATE,
    COLOURS,
    ENV_FAILURE,
    INVALID_PARAMS,
    INVALID_REQUEST,
    METHOD_NOT_FOUND,
    PARSE_ERROR,
    PROPERTIES,
    PROTOCOL_VERSION,
    RELATIONS,
    UNSUPPORTED_VERSION,
    ProtocolError,
    is_valid_name,
    nearest_colour,
)
from .server import serve

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "JSON",
    "Environment",
    "ProtocolError",
    "serve",
    # builders
    "answer_error",
    "atom",
    "bad_state",
    "check_settings",
    "decode_handle",
    "description",
    "encode_handle",
    "failure",
    "feature",
    "hidden",
    "int_setting",
    "invalid_params",
    "obj",
    "obj_type",
    "predicate",
    "question",
    "resolve_objects",
    "run_default",
    "setting",
    "skill",
    "state",
    "success",
    "task",
    # images
    "Canvas",
    "b64",
    "unb64",
    "png_gray8",
    "png_gray16",
    "png_rgb",
    "png_rgba",
    "read_png",
    "render_result",
    # protocol constants
    "PROTOCOL_VERSION",
    "PARSE_ERROR",
    "INVALID_REQUEST",
    "METHOD_NOT_FOUND",
    "INVALID_PARAMS",
    "BAD_STATE",
    "UNSUPPORTED_VERSION",
    "ENV_FAILURE",
    "RELATIONS",
    "PROPERTIES",
    "COLOURS",
    "is_valid_name",
    "nearest_colour",
]

