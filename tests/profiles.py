"""The suite's Hypothesis profiles, and the case counts that follow them.

``python -m pytest`` runs the ``default`` profile: the counts the tests are written with,
derandomised where a test says so. ``--hypothesis-profile=long`` runs the long profile: the
fuzz tests' 5,000 mission files, 2,000 random hops and 100 runs through the executable, from
the whole documented input space, randomly seeded; every other property test with
:data:`LONG_FACTOR` times its examples; the robust acceptance campaigns with 1,000 runs (the
bench's count). Registered when tests/conftest.py imports this module, before Hypothesis loads
the profile; a test module calls :func:`is_long` and :func:`examples` at its import, after.
"""

from __future__ import annotations

from hypothesis import HealthCheck, settings

__all__ = ["LONG_FACTOR", "examples", "is_long", "register"]

LONG_FACTOR = 20
"""How many times its examples a property test runs under the long profile."""


def register():
    """Register the ``long`` profile (tests/conftest.py does, before the profile is loaded)."""
    settings.register_profile("long", max_examples=2000, deadline=None, database=None,
                              suppress_health_check=list(HealthCheck))


register()


def is_long() -> bool:
    """Whether the long profile is loaded."""
    return settings.default.max_examples >= settings.get_profile("long").max_examples


def examples(n: int) -> int:
    """``n`` examples, or :data:`LONG_FACTOR` × ``n`` under the long profile."""
    return n * LONG_FACTOR if is_long() else n
