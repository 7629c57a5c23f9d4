"""Old path of :mod:`biped_gym.tools.video` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.video`` gives the very module ``biped_gym.tools.video`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.video``.
"""

import sys

from biped_gym.tools import video as _module
sys.modules[__name__] = _module
