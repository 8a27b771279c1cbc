"""Test configuration shared by every test module.

Hypothesis explores new random examples on every local run (and keeps the
failures it finds in .hypothesis/); under CI (``CI`` set) it is derandomised,
so a landing is judged on the same examples every time and cannot fail by the
luck of one draw.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
# A long hunt, by hand: IMUKIT_HYPOTHESIS=thorough python -m pytest
settings.register_profile("thorough", deadline=None, print_blob=True, max_examples=2000)
settings.load_profile(
    os.environ.get("IMUKIT_HYPOTHESIS") or ("ci" if os.environ.get("CI") else "dev")
)
