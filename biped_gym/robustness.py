"""Old path of :mod:`biped_gym.tools.robustness` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.robustness`` gives the very module ``biped_gym.tools.robustness`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.robustness``.
"""

import sys

from biped_gym.tools import robustness as _module
sys.modules[__name__] = _module
