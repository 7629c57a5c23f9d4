"""Old path of :mod:`biped_gym.tools.experiments`, where the tool moved.

``import biped_gym.experiments`` gives the very module ``biped_gym.tools.experiments`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.experiments``.
"""

import sys

from biped_gym.tools import experiments as _module
sys.modules[__name__] = _module
