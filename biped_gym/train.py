"""Old path of :mod:`biped_gym.tools.train` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.train`` gives the very module ``biped_gym.tools.train`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.train``.
"""

import sys

from biped_gym.tools import train as _module
sys.modules[__name__] = _module
