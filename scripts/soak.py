#!/usr/bin/env python
"""Thin entry point: same as ``biped-gym soak``; run with ``--help`` for the options."""

from __future__ import annotations

import sys

from biped_gym.tools.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["soak", *sys.argv[1:]]))
