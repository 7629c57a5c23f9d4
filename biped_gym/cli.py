"""Old path of :mod:`biped_gym.tools.cli` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.cli`` gives the very module ``biped_gym.tools.cli`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.cli``.
"""

import sys

from biped_gym.tools import cli as _module

if __name__ == "__main__":  # python -m biped_gym.cli
    raise SystemExit(_module.main())
sys.modules[__name__] = _module
