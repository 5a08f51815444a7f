"""Test configuration: a deterministic hypothesis profile for CI (``CI`` set in the environment),
so that a clean run explores the same examples every time."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

# helper modules that several test files import: their asserts report as a test's do
pytest.register_assert_rewrite("codegen_support", "margins_pc_support")

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
