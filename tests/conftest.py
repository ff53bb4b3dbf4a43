"""Fixtures and settings for every test."""

import os
import signal

import pytest
from hypothesis import settings

# The property tests draw the same examples on every run (a CI failure can be reproduced, and a
# run is never failed by luck); HYPOTHESIS_PROFILE=explore draws new ones, to look for bugs.
settings.register_profile("deterministic", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))


@pytest.fixture(autouse=True)
def ctrl_c_raises_keyboard_interrupt():
    """SIGINT raises KeyboardInterrupt during each test, as in a terminal, however pytest was started.

    A command started in the background of a script (``make test &``, ``nohup ... &``) inherits
    SIGINT ignored, and Python then installs no handler of its own; the tests of Ctrl-C handling
    (which send SIGINT to this process and check the handler is restored) need the usual one.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
