"""Suite-wide test settings.

Hypothesis property tests draw their examples deterministically under CI (``CI`` set in
the environment), so a run is reproducible and a red build is never a random draw; on a
developer's machine they keep exploring new examples (and the example database replays
any failure found).
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
