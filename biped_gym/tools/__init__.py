"""The application layer: the tools built on the env, the controller and the wrappers.

Layering (no import back up): ``robot`` → ``envs`` → ``controllers`` → ``policies`` →
``wrappers`` → ``tools``. The modules: :mod:`~biped_gym.tools.evaluate` (the evaluation
harness), :mod:`~biped_gym.tools.experiments` (the paper's experiment table),
:mod:`~biped_gym.tools.push_map`, :mod:`~biped_gym.tools.robustness`,
:mod:`~biped_gym.tools.bench`, :mod:`~biped_gym.tools.train`,
:mod:`~biped_gym.tools.plots`, :mod:`~biped_gym.tools.video`,
:mod:`~biped_gym.tools.provenance` and :mod:`~biped_gym.tools.cli` (``biped-gym``, the
only module that parses arguments). The old paths (``biped_gym.evaluate`` ...) keep working.
"""
