"""The exit codes: one table (rtahs/exits.py), and README.md's table lists exactly its codes."""

from __future__ import annotations

import re
from pathlib import Path

from rtahs import exits

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_lists_every_exit_code_and_no_other() -> None:
    table = README.read_text().split("Exit codes, for every command:", 1)[1].split("\n\n", 2)[1]
    listed = {int(code) for code in re.findall(r"^\|\s*(\d+)\s*\|", table, flags=re.M)}
    defined = {value for name, value in vars(exits).items() if name.startswith("EXIT_")}
    assert listed == defined
