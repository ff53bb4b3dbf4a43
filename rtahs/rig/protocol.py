"""The remote rig's wire format: little-endian ``struct`` datagrams over UDP (docs/remote-rig.md).

Every datagram starts with ``HEADER``: the magic ``b"RTRG"``, the protocol version
(``VERSION``) and the message type. The bodies are fixed ``struct`` layouts, except the text
tails of ``HELLO``/``WELCOME`` (the channel layout), ``RESET`` (the run's rig configuration, JSON)
and ``REFUSED`` (why). The measurement and command vectors are those of ``rtahs.channels``:
``N_MEAS`` float64 measurement channels (``MEASUREMENT_CHANNELS``) and ``N_DOF`` float64 command
values (the ``command_*`` controller channels); the handshake carries their names so that both
ends agree on the layout, not only on its length.

This module only packs and unpacks; ``rtahs.rig.remote`` (the controller's side) and
``rtahs.rig.server`` (the rig's side) own the sockets and the timing.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from rtahs import channels as ch

MAGIC = b"RTRG"
VERSION = 1
MAX_DATAGRAM = 65_507  # the largest UDP payload over IPv4

HELLO, WELCOME, RESET, READY, COMMAND, MEASUREMENT, BYE, STATS, REFUSED = range(1, 10)

STATE_OK = 0  # the measurement is the rig's
STATE_ENDED = 1  # the server's watchdog ended the run (commands stopped): no measurement, the motors were ramped to rest

HEADER = struct.Struct("<4sHB")
_LINK = struct.Struct("<ddHH")  # dt_s, timeout_ms, n_meas, n_command; then the channel names, "\n"-joined, UTF-8
_RESET = struct.Struct(f"<IQQ{ch.N_DOF}d")  # run, seed, n_ticks, initial position; then the rig configuration, JSON
_LIMITS = struct.Struct("<6dI")  # stroke, load-cell range, accelerometer range, support arm, mass, inertia; noisy-channel bit mask
_READY = struct.Struct(f"<I{_LIMITS.format[1:]}{ch.N_MEAS}d")  # run, limits, the measurement of tick 0
_COMMAND = struct.Struct(f"<IQ{ch.N_DOF}d")  # run, sequence number (the tick), command
_MEASUREMENT = struct.Struct(f"<IQB{ch.N_MEAS}d")  # run, sequence number answered, state, the measurement of the next tick
_RUN = struct.Struct("<I")  # BYE: run
_STATS = struct.Struct("<IQQQQ")  # run, commands applied, duplicates answered again, datagrams dropped (injected), watchdog ramps
_REFUSED = struct.Struct("<H")  # text length; then the text, UTF-8

COMMAND_CHANNELS = ch.CONTROLLER_CHANNELS[ch.OUT_COMMAND : ch.OUT_COMMAND + ch.N_DOF]


class ProtocolError(ValueError):
    """A datagram that is not a message of this protocol version."""


def layout() -> str:
    """The channel layout both ends must agree on: measurement names, then command names."""
    return "\n".join(c.name for c in ch.MEASUREMENT_CHANNELS + COMMAND_CHANNELS)


def _header(kind: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, kind)


def kind_of(datagram: bytes) -> tuple[int, bytes]:
    """The message type of ``datagram`` and its body; ``ProtocolError`` for a foreign datagram
    or another protocol version."""
    if len(datagram) < HEADER.size:
        raise ProtocolError(f"a datagram of {len(datagram)} bytes is shorter than the header")
    magic, version, kind = HEADER.unpack_from(datagram)
    if magic != MAGIC:
        raise ProtocolError(f"magic {magic!r} is not {MAGIC!r}")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}; this rtahs speaks version {VERSION}")
    return kind, datagram[HEADER.size :]


def _fixed(layout_: struct.Struct, body: bytes, what: str) -> tuple:
    if len(body) < layout_.size:
        raise ProtocolError(f"a {what} body of {len(body)} bytes; it takes {layout_.size}")
    return layout_.unpack_from(body)


@dataclass(frozen=True)
class Link:
    """The handshake (``HELLO`` from the controller, ``WELCOME`` back): tick, timeout, layout."""

    dt_s: float
    timeout_ms: float
    channel_layout: str

    def pack(self, kind: int) -> bytes:
        names = self.channel_layout.encode()
        return _header(kind) + _LINK.pack(self.dt_s, self.timeout_ms, ch.N_MEAS, ch.N_DOF) + names

    @classmethod
    def unpack(cls, body: bytes) -> "Link":
        dt_s, timeout_ms, n_meas, n_command = _fixed(_LINK, body, "handshake")
        names = body[_LINK.size :].decode(errors="replace")
        if (n_meas, n_command) != (ch.N_MEAS, ch.N_DOF):
            raise ProtocolError(f"{n_meas} measurement and {n_command} command channels; this rtahs has {ch.N_MEAS} and {ch.N_DOF}")
        return cls(dt_s, timeout_ms, names)


@dataclass(frozen=True)
class Reset:
    """``RESET``: start run ``run`` (the rig at ``initial_position``, the seed, its length, its rig)."""

    run: int
    seed: int
    n_ticks: int
    initial_position: tuple[float, ...]
    rig_json: str

    def pack(self) -> bytes:
        return _header(RESET) + _RESET.pack(self.run, self.seed, self.n_ticks, *self.initial_position) + self.rig_json.encode()

    @classmethod
    def unpack(cls, body: bytes) -> "Reset":
        run, seed, n_ticks, *position = _fixed(_RESET, body, "RESET")
        return cls(run, seed, n_ticks, tuple(position), body[_RESET.size :].decode())


@dataclass(frozen=True)
class Ready:
    """``READY``: run ``run`` is at rest; the rig's limits (``RigLimits`` fields, the noisy
    channels as a bit mask) and the measurement of tick 0."""

    run: int
    limits: tuple[float, ...]
    noisy_mask: int
    measurement: np.ndarray

    def pack(self) -> bytes:
        return _header(READY) + _READY.pack(self.run, *self.limits, self.noisy_mask, *self.measurement)

    @classmethod
    def unpack(cls, body: bytes) -> "Ready":
        values = _fixed(_READY, body, "READY")
        return cls(values[0], tuple(values[1:7]), values[7], np.array(values[8:], dtype=np.float64))


def pack_command(run: int, seq: int, command: np.ndarray) -> bytes:
    """``COMMAND``: the set point of tick ``seq`` of run ``run``."""
    return _header(COMMAND) + _COMMAND.pack(run, seq, *command)


def unpack_command(body: bytes) -> tuple[int, int, np.ndarray]:
    run, seq, *command = _fixed(_COMMAND, body, "COMMAND")
    return run, seq, np.array(command, dtype=np.float64)


def pack_measurement(run: int, seq: int, state: int, measurement: np.ndarray) -> bytes:
    """``MEASUREMENT``: the answer to command ``seq``: the measurement of tick ``seq + 1``."""
    return _header(MEASUREMENT) + _MEASUREMENT.pack(run, seq, state, *measurement)


def unpack_measurement(body: bytes) -> tuple[int, int, int, np.ndarray]:
    run, seq, state, *measurement = _fixed(_MEASUREMENT, body, "MEASUREMENT")
    return run, seq, state, np.array(measurement, dtype=np.float64)


def pack_bye(run: int) -> bytes:
    """``BYE``: run ``run`` is over; the server answers with its ``STATS``."""
    return _header(BYE) + _RUN.pack(run)


def unpack_run(body: bytes) -> int:
    return _fixed(_RUN, body, "BYE")[0]


STATS_FIELDS = ("commands", "duplicates", "dropped", "watchdog_ramps")


def pack_stats(run: int, stats: dict[str, int]) -> bytes:
    """``STATS``: what the server counted over run ``run`` (``STATS_FIELDS``)."""
    return _header(STATS) + _STATS.pack(run, *(stats[name] for name in STATS_FIELDS))


def unpack_stats(body: bytes) -> tuple[int, dict[str, int]]:
    run, *values = _fixed(_STATS, body, "STATS")
    return run, dict(zip(STATS_FIELDS, values))


def pack_refused(text: str) -> bytes:
    """``REFUSED``: the server will not serve this request, and why (one line)."""
    data = text.encode()[: MAX_DATAGRAM - HEADER.size - _REFUSED.size]
    return _header(REFUSED) + _REFUSED.pack(len(data)) + data


def unpack_refused(body: bytes) -> str:
    (n,) = _fixed(_REFUSED, body, "REFUSED")
    return body[_REFUSED.size : _REFUSED.size + n].decode(errors="replace")
