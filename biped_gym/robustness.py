"""Old path of :mod:`biped_gym.tools.robustness`, where the tool moved.

``import biped_gym.robustness`` gives the very module ``biped_gym.tools.robustness`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.robustness``.
"""

import sys

from biped_gym.tools import robustness as _module
sys.modules[__name__] = _module
