"""What identifies a run: the inputs its id hashes, and the hash.

``run_id`` is a hash of a run's inputs (``RUN_INPUTS``, as JSON data), so a resumed campaign
recognises a run that already finished and ``verify`` recomputes it from run.json.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

RUN_ID_HEX = 16
RUN_INPUTS = ("procedure", "params", "rig", "controller", "seed")  # what a run id hashes (run.json holds each)
SETTINGS = ("rig", "controller")  # the inputs a campaign sets for all its steps, and a step for itself


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: the text run ids and seeds are hashed from."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def sha256_of(value: Any) -> bytes:
    """The sha256 of ``value``'s canonical JSON (run ids, seeds)."""
    return hashlib.sha256(canonical_json(value).encode()).digest()


def run_id_of(inputs: dict[str, Any]) -> str:
    """The run id of a run's ``RUN_INPUTS`` (as JSON data): a resumed or verified folder recomputes it."""
    return sha256_of({key: inputs[key] for key in RUN_INPUTS}).hex()[:RUN_ID_HEX]
