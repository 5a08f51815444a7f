"""Test configuration: a deterministic hypothesis profile for CI (``CI`` set in the environment),
so that a clean run explores the same examples every time."""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
