"""Fixtures and settings for every test."""

import os
import signal

import pytest
from hypothesis import settings

# The property tests draw the same examples on every run, with Hypothesis's own "ci" profile
# (derandomized, no deadline): a CI failure can be reproduced and no run fails or passes by luck.
# HYPOTHESIS_PROFILE=default draws new examples each run, to look for bugs.
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(autouse=True)
def ctrl_c_raises_keyboard_interrupt():
    """SIGINT raises KeyboardInterrupt during each test, as in a terminal, however pytest was started.

    A command started in the background of a script (``make test &``, ``nohup ... &``) inherits
    SIGINT ignored, and Python then installs no handler of its own. The tests of Ctrl-C handling
    need the usual one: they send SIGINT to this process and check the handler is restored, and
    the campaign processes they start would inherit an ignored SIGINT across exec.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
