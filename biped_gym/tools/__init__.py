"""The application layer: the tools built on the env, the controller and the wrappers.

Layering (no import back up): ``robot`` → ``envs`` → ``controllers`` → ``policies`` →
``wrappers`` → ``tools``. Shared by the tools: :mod:`~biped_gym.tools.policy_spec` (a
policy from a spec), :mod:`~biped_gym.tools.parallel` (the process pool and its progress
bar) and :mod:`~biped_gym.tools.provenance` (commit and versions behind a result).

The modules: :mod:`~biped_gym.tools.evaluate` (the evaluation harness),
:mod:`~biped_gym.tools.experiments` (the paper's experiment table, data in
``biped_gym/configs/experiments.yaml``), :mod:`~biped_gym.tools.push_map`,
:mod:`~biped_gym.tools.robustness`, :mod:`~biped_gym.tools.bench`,
:mod:`~biped_gym.tools.train`, :mod:`~biped_gym.tools.plots`, :mod:`~biped_gym.tools.video`
and :mod:`~biped_gym.tools.cli` (``biped-gym``, the only module that parses arguments;
:mod:`~biped_gym.tools.commands` runs the sub-commands). The old paths
(``biped_gym.evaluate`` ...) keep working.
"""
