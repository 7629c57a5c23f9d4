"""Old path of :mod:`biped_gym.tools.push_map` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.push_map`` gives the very module ``biped_gym.tools.push_map`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.push_map``.
"""

import sys

from biped_gym.tools import push_map as _module
sys.modules[__name__] = _module
