"""Old path of :mod:`biped_gym.tools.push_map`, where the tool moved.

``import biped_gym.push_map`` gives the very module ``biped_gym.tools.push_map`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.push_map``.
"""

import sys

from biped_gym.tools import push_map as _module
sys.modules[__name__] = _module
