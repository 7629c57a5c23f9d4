"""Old path of :mod:`biped_gym.tools.train`, where the tool moved.

``import biped_gym.train`` gives the very module ``biped_gym.tools.train`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.train``.
"""

import sys

from biped_gym.tools import train as _module
sys.modules[__name__] = _module
