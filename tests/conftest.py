"""Fixtures for every test."""

import signal

import pytest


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
