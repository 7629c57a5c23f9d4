"""Old path of :mod:`biped_gym.tools.experiments` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.experiments`` gives the very module ``biped_gym.tools.experiments`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.experiments``.
"""

import sys

from biped_gym.tools import experiments as _module
sys.modules[__name__] = _module
