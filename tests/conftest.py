"""Settings every test shares."""

from hypothesis import settings

# Speed is measured in benchmarks/, not timed in tests: Hypothesis's per-example deadline only
# tells how busy the machine was (two cores running servers, workers and a browser).
settings.register_profile("arcball", deadline=None)
settings.load_profile("arcball")
