"""Old path of :mod:`biped_gym.tools.video`, where the tool moved.

``import biped_gym.video`` gives the very module ``biped_gym.tools.video`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.video``.
"""

import sys

from biped_gym.tools import video as _module
sys.modules[__name__] = _module
