"""What the PyBullet worlds share above the simulator: the scene's base, the learner's rows
of features, the camera's protocol result, the dispatch of ``perceive`` questions and the
failure log. The worlds keep what differs: objects, truth, skills."""

import sys
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from vispred_env import JSON, invalid_params
from vispred_env.images import b64, png_gray8, png_rgb
from vispred_env.protocol import BBOX_FEATURES

from .sim import Sim, Vec3, mask_of

#: An object as a world names it: its kind (``robot``, ``table``, ``block``, …) and number.
Obj = Tuple[str, int]


def ensure_base(
    sim: Sim, table_half: Vec3, table_centre: Vec3, table_rgb: Sequence[float], joints: Sequence[float]
) -> Tuple[int, int]:
    """The table and the Panda, built on the first call and kept (see :meth:`Sim.clear`);
    every other body removed and the arm set to ``joints``."""
    if not sim.base:
        sim.reset()
        sim.box(table_half, table_centre, tuple(table_rgb) + (1.0,))
        sim.load_panda((0.0, 0.0, 0.0), joints)
        sim.keep_base()
    sim.clear()
    sim.set_joints(joints)
    table, robot = sim.base
    return table, robot


def finish_rows(feats: Dict[str, Dict[str, float]]) -> Dict[str, Dict[str, float]]:
    """Every row with its ``bbox_*`` features (vispred fills them from the mask) and values
    rounded to 1e-6, ``-0.0`` made ``0.0``, so equal states send equal rows."""
    for row in feats.values():
        for f in BBOX_FEATURES:
            row[f] = 0.0
        for key, v in list(row.items()):
            row[key] = round(v, 6) + 0.0
    return feats


def camera_result(
    sim: Sim, size: Tuple[int, int], eye: Vec3, look_at: Vec3, fov: float, bodies: Dict[int, int]
) -> Dict[str, JSON]:
    """``render``'s result: the camera image and the mask, each pixel 1 + the task position
    of the object whose body (``bodies``: body → position) is seen there."""
    width, height = size
    rgb, seg = sim.camera(width, height, eye, look_at, fov)
    return {
        "width": width,
        "height": height,
        "image": b64(png_rgb(width, height, rgb)),
        "mask": b64(png_gray8(width, height, bytes(mask_of(seg, bodies)))),
    }


def answer_question(
    q: Dict[str, JSON],
    field: str,
    index: Callable[[str, str], Obj],
    relation: Callable[[str, Obj, Obj], JSON],
    prop: Callable[[str, Obj, Optional[JSON]], JSON],
) -> JSON:
    """One ``perceive`` question answered by ``relation`` or ``prop``, its objects resolved
    by ``index(name, field)``; a wrong number of objects is ``-32602``."""
    args: List[Obj] = [index(str(a), "%s.args[%d]" % (field, i)) for i, a in enumerate(q["args"])]
    if "relation" in q:
        if len(args) != 2:
            raise invalid_params("a relation takes two objects", field + ".args")
        return relation(str(q["relation"]), args[0], args[1])
    if len(args) != 1:
        raise invalid_params("a property takes one object", field + ".args")
    return prop(str(q["property"]), args[0], q.get("colour"))


def log_failure(skill_name: str, args: Sequence[str], reason: str) -> None:
    """One line per physics failure on standard error (vispred keeps it in the run's
    env-stderr.log), so that a run's failures can be counted by reason."""
    print("failed: %s(%s): %s" % (skill_name, ", ".join(args), reason), file=sys.stderr, flush=True)
