"""Settings for the whole suite: no verdict depends on how fast the machine is.

Hypothesis would otherwise fail a test whose examples take more than 200 ms
(its deadline) or whose data is slow to generate (the too_slow health check):
both measure wall time, which a busy machine stretches. A test's own
@settings keep this profile's values for what they do not set.
"""

from hypothesis import HealthCheck, settings

settings.register_profile("mciscript", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("mciscript")
