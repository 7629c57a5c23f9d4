"""Evaluation harness: run any SB3-style policy on ``BipedWBC-v0`` scenarios.

A *policy* is anything with Stable-Baselines3's
``predict(observation, state=None, episode_start=None, deterministic=True)``
method: :class:`~biped_gym.controllers.policy.WBCPolicy`, a loaded SB3 model, or
a hand-written object. It receives observations only (a batch of one, as SB3's
``evaluate_policy`` passes them), never ``info``.

Example:
    >>> from biped_gym.evaluate import evaluate
    >>> rows = evaluate("wbc", "flat_walk", episodes=1, seed=0)
    >>> rows[0]["survived"], rows[0]["distance_m"]

Each episode gives one *row*: a flat ``dict`` with the scenario, seed, step
count, wall time, return and every key of the env's ``info["episode_metrics"]``.
With ``record=True`` a row also carries ``"trace"`` (per-step arrays taken from
``info`` and the simulator, see :data:`TRACE_KEYS`) and, when the policy has a
``diagnostics()`` method (``WBCPolicy``), ``"diagnostics"`` (its per-tick arrays).

This module gathers the harness's public names (``biped_gym.evaluate`` re-exports
them): policy specs (:mod:`biped_gym.tools.policy_spec`), episodes and
:func:`evaluate` (:mod:`biped_gym.tools.rollout`), the head-to-head comparison
(:mod:`biped_gym.tools.head_to_head`) and result files (:mod:`biped_gym.tools.results`).
"""

from __future__ import annotations

from biped_gym.tools.head_to_head import format_head_to_head, head_to_head, summarize
from biped_gym.tools.policy_spec import (
    AGENT_ALGOS,
    POLICY_NAMES,
    PolicySpec,
    SupportsPredict,
    ZeroPolicy,
    agent_kind,
    cached_policy,
    load_agent_policy,
    make_policy,
    parse_policy_config,
    parse_policy_spec,
    policy_label,
    policy_spec_label,
    read_agent_meta,
    residual_meta_path,
    vecnormalize_path,
)
from biped_gym.tools.results import ROW_META_KEYS, jsonable, rows_for_json, write_results
from biped_gym.tools.results import _jsonable  # noqa: F401 - the name used before
from biped_gym.tools.rollout import (
    SUCCESS_DISTANCE_FRACTION,
    TRACE_KEYS,
    episode_success,
    evaluate,
    make_env,
    run_episode,
    scenario_label,
)

__all__ = [
    "AGENT_ALGOS",
    "POLICY_NAMES",
    "ROW_META_KEYS",
    "SUCCESS_DISTANCE_FRACTION",
    "TRACE_KEYS",
    "PolicySpec",
    "SupportsPredict",
    "ZeroPolicy",
    "agent_kind",
    "cached_policy",
    "episode_success",
    "evaluate",
    "format_head_to_head",
    "head_to_head",
    "jsonable",
    "load_agent_policy",
    "make_env",
    "make_policy",
    "parse_policy_config",
    "parse_policy_spec",
    "policy_label",
    "policy_spec_label",
    "read_agent_meta",
    "residual_meta_path",
    "rows_for_json",
    "run_episode",
    "scenario_label",
    "summarize",
    "vecnormalize_path",
    "write_results",
]
