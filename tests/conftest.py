"""Test-suite settings: hypothesis without per-example deadlines.

Property tests check values, not speed; a 200 ms deadline per example fails at
random on a loaded 2-core machine (timing figures live in the benches).
"""
from hypothesis import settings

settings.register_profile("equitac", deadline=None)
settings.load_profile("equitac")
