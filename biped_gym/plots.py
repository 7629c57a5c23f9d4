"""Old path of :mod:`biped_gym.tools.plots` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.plots`` gives the very module ``biped_gym.tools.plots`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.plots``.
"""

import sys

from biped_gym.tools import plots as _module
sys.modules[__name__] = _module
