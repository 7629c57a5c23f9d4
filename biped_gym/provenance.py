"""Old path of :mod:`biped_gym.tools.provenance`, where the tool moved.

``import biped_gym.provenance`` gives the very module ``biped_gym.tools.provenance`` (one object:
what is set on one is seen through the other). New code imports ``biped_gym.tools.provenance``.
"""

import sys

from biped_gym.tools import provenance as _module
sys.modules[__name__] = _module
