"""Old path of :mod:`biped_gym.tools.plots`, where the tool moved.

``import biped_gym.plots`` gives the very module ``biped_gym.tools.plots`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.plots``.
"""

import sys

from biped_gym.tools import plots as _module
sys.modules[__name__] = _module
