"""Old path of :mod:`biped_gym.tools.cli`, where the tool moved.

``import biped_gym.cli`` gives the very module ``biped_gym.tools.cli`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.cli``.
"""

import sys

from biped_gym.tools import cli as _module

if __name__ == "__main__":  # python -m biped_gym.cli
    raise SystemExit(_module.main())
sys.modules[__name__] = _module
