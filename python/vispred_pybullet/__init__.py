"""vispred's worlds with real physics: the paper's domains in PyBullet with a Franka Panda,
served over vispred's environment protocol (docs/env-protocol.md) through ``vispred_env``.

- :mod:`vispred_pybullet.sim` — a fresh simulation per call, the Panda's motions and grasps,
  contacts and the camera;
- :mod:`vispred_pybullet.cover` — Cover (``python3 -m vispred_pybullet.cover``);
- :mod:`vispred_pybullet.blocks` — Blocks (``python3 -m vispred_pybullet.blocks``).

Each world ships its oracle model under ``models/WORLD/oracle`` (for ``vispred eval --model``).

Install with ``scripts/setup-pybullet.sh`` (a virtual environment with ``pybullet`` and
``numpy``); the rest of vispred does not need them.
"""
