"""Shared pytest configuration.

Hypothesis runs derandomised: every run (and CI) explores the same examples, so a
failure is reproducible and a green run cannot turn red by chance.  Set
``HYPOTHESIS_PROFILE=explore`` to search fresh examples locally.
"""
import os

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

# Designs are cached on disk (saf_core._util.disk_cache); the tests compute their own, in a
# fresh folder per session, so a cache left by notebooks can neither help nor mask a bug.
if "SAF_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["SAF_CACHE_DIR"] = tempfile.mkdtemp(prefix="saf-test-cache-")
