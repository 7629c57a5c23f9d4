"""The evaluation harness, ``biped_gym.evaluate`` (stable public path).

The code lives in :mod:`biped_gym.tools.evaluate` (and the modules it draws on); this
module re-exports its public names, so ``from biped_gym.evaluate import evaluate,
make_policy, make_env`` keeps working::

    >>> from biped_gym.evaluate import evaluate
    >>> rows = evaluate("wbc", "flat_walk", episodes=1, seed=0)
"""

from biped_gym.tools.evaluate import (
    AGENT_ALGOS,
    POLICY_NAMES,
    ROW_META_KEYS,
    SUCCESS_DISTANCE_FRACTION,
    TRACE_KEYS,
    SupportsPredict,
    ZeroPolicy,
    agent_kind,
    episode_success,
    evaluate,
    format_head_to_head,
    head_to_head,
    load_agent_policy,
    make_env,
    make_policy,
    parse_policy_config,
    policy_label,
    read_agent_meta,
    residual_meta_path,
    rows_for_json,
    run_episode,
    scenario_label,
    summarize,
    vecnormalize_path,
    write_results,
)

__all__ = [
    "AGENT_ALGOS",
    "POLICY_NAMES",
    "ROW_META_KEYS",
    "SUCCESS_DISTANCE_FRACTION",
    "TRACE_KEYS",
    "SupportsPredict",
    "ZeroPolicy",
    "agent_kind",
    "episode_success",
    "evaluate",
    "format_head_to_head",
    "head_to_head",
    "load_agent_policy",
    "make_env",
    "make_policy",
    "parse_policy_config",
    "policy_label",
    "read_agent_meta",
    "residual_meta_path",
    "rows_for_json",
    "run_episode",
    "scenario_label",
    "summarize",
    "vecnormalize_path",
    "write_results",
]
