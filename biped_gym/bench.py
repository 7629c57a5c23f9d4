"""Old path of :mod:`biped_gym.tools.bench`, where the tool moved.

``import biped_gym.bench`` gives the very module ``biped_gym.tools.bench`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.bench``.
"""

import sys

from biped_gym.tools import bench as _module
sys.modules[__name__] = _module
