"""Test configuration: hypothesis profiles.

CI runs a fixed-seed, bounded profile; set BACKSIM_HYPOTHESIS=long for a longer search:
``BACKSIM_HYPOTHESIS=long pytest tests/test_properties.py``.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    max_examples=8,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "long", max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("BACKSIM_HYPOTHESIS", "ci"))
