"""Every command's exit codes: the one table (README.md, "Exit codes", explains each)."""

from __future__ import annotations

EXIT_OK = 0  # done: every run finished, the command did what it says
EXIT_FAILED = 1  # some run failed, aborted or did not run; a stored run not intact; a replay that differs
EXIT_INVALID = 2  # invalid input, no campaign results there, a folder in use, --fresh on a foreign file
EXIT_FILESYSTEM = 3  # the disk full, a folder read-only, a link or fifo where rtahs keeps its own files
EXIT_INTERRUPTED = 130  # 128 + SIGINT: Ctrl-C or SIGTERM
EXIT_OUTPUT_CLOSED = 141  # 128 + SIGPIPE: standard output was closed
