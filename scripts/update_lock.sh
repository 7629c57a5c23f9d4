#!/usr/bin/env bash
# Re-resolve requirements.lock (the whole dependency set of the README's commands and CI)
# from pyproject.toml's ranges, with pip-tools. Usage: scripts/update_lock.sh
# Afterwards run the main job and the tests on the new versions before committing the lock.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
python -m piptools compile --quiet --extra test --extra rl --extra video --extra ray --strip-extras \
    --no-emit-index-url --no-emit-find-links --output-file requirements.lock pyproject.toml
# torch: the CPU build (a "+cpu" local version) is what resolves here; pin the public version
# so that `pip install torch==2.13.0` semantics apply (an unpinned torch pulls a CUDA build).
sed -i -E 's/^torch==([0-9.]+)\+cpu$/torch==\1/' requirements.lock
