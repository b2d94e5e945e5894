"""Suite-wide test settings.

Hypothesis property tests draw their examples deterministically under CI (``CI`` set in
the environment), so a run is reproducible and a red build is never a random draw; on a
developer's machine they keep exploring new examples (and the example database replays
any failure found).

The build cache (:mod:`ocp.cache`) is pointed at a private folder made for the session
(``ARPO_CACHE``), so the suite never reads or writes the user's own cache, and the NLP
solver cache is off (``ARPO_NO_CACHE``: storing solvers would only add serialisation time
to the suite); the tests of the cache turn it on where they need it
(``ocp.cache.caching(True)``). Compiled JIT libraries use the session folder too.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

_SESSION_CACHE = tempfile.mkdtemp(prefix="arpo-test-cache-")
os.environ["ARPO_CACHE"] = _SESSION_CACHE
os.environ["ARPO_NO_CACHE"] = "1"


@pytest.fixture(scope="session", autouse=True)
def _session_build_cache() -> Iterator[str]:
    """The session's build-cache folder, removed at the end of the session."""
    yield _SESSION_CACHE
    shutil.rmtree(_SESSION_CACHE, ignore_errors=True)
