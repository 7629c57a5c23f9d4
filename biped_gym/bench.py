"""Old path of :mod:`biped_gym.tools.bench` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.bench`` gives the very module ``biped_gym.tools.bench`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.bench``.
"""

import sys

from biped_gym.tools import bench as _module
sys.modules[__name__] = _module
