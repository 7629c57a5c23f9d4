#!/usr/bin/env python
"""Thin entry point: same as ``biped-gym train``; run with ``--help`` for the options.

Example (the committed push-recovery agent, see README "Residual RL")::

    taskset -c 1 python scripts/train_residual.py --config ppo_residual \
        --out models/residual_ppo_push.zip --timesteps 200000
"""

from __future__ import annotations

import sys

from biped_gym.tools.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["train", *sys.argv[1:]]))
