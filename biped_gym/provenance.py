"""Old path of :mod:`biped_gym.tools.provenance` (the tools moved to :mod:`biped_gym.tools`).

``import biped_gym.provenance`` gives the very module ``biped_gym.tools.provenance`` (one object, so
attributes set on one are seen through the other); new code imports ``biped_gym.tools.provenance``.
"""

import sys

from biped_gym.tools import provenance as _module
sys.modules[__name__] = _module
