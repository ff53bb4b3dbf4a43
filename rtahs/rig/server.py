"""``rtahs rig-server``: a local rig served over UDP to one controller (docs/remote-rig.md).

One socket, one client at a time (a ``HELLO`` from a new address takes over), one run at a
time. ``RESET`` builds the local rig from the run's configuration and brings it to rest;
each ``COMMAND`` with the next sequence number steps it one tick and is answered with the next
tick's measurement; the same sequence number again (the client resent it: the command or its
answer was lost) is answered from the cache without stepping. Nothing else steps the rig, so a
lock-step run is the same arithmetic as a run on the local rig.

**Watchdog.** While a run is under way, a ``COMMAND`` must come within the client's
``timeout_ms`` (from its ``HELLO``) of the previous one. When none does, the server ramps its own
motors to rest from the last set point (half cosine over ``ramp_to_rest_s``, at the wall clock's
pace with ``--realtime``), ends the run and answers its later commands with ``STATE_ENDED``.

**Injected loss** (``drop_fraction``, for tests of the client's resends): each ``COMMAND`` that
arrives and each ``MEASUREMENT`` about to leave is dropped with that probability, from one
generator seeded with ``seed``; handshakes, ``BYE`` and ``STATS`` are never dropped. Drops are
counted and reported in the run's ``STATS``.

**Which rigs** (``--kind``): any backend ``rtahs.rig.registry.SERVABLE_KINDS`` names (stepped
tick by tick, built from a campaign's ``rig:`` block, not itself networked); today that is the
simulated rig alone.

**Clocks.** The server answers each command as it comes, in real time as in lock-step: it never
steps the rig by its own clock. The run's one clock is the controller's paced loop (``rtahs
campaign --realtime`` sends a command every Δt of the wall clock and trips ``deadline_overrun``
when it falls behind), so a served simulated rig advances at the wall clock's pace exactly when
the controller does, and its data are the local rig's either way. A second clock here would
drift from the controller's and need a rule for a tick without a command; the watchdog is that
rule. What runs on the server's wall clock is what the server does alone: the watchdog
(``timeout_ms`` of ``time.monotonic`` without a command) and, with ``realtime``, the ramp to rest
that follows it, one set point every Δt, as motors would move (lock-step ramps at once). With
``realtime`` the serving loop also takes what the OS grants (``rtahs.realtime``, on the lowest
CPU allowed).
"""

from __future__ import annotations

import json
import math
import socket
import sys
import time
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np
from pydantic import ValidationError

from rtahs import channels as ch
from rtahs.config import ConfigError, RigConfig
from rtahs.realtime import realtime_means, wait_until_ns
from rtahs.rig import protocol as wire
from rtahs.rig.base import Rig
from rtahs.rig.registry import DEFAULT_KIND, servable

IDLE_POLL_S = 0.5  # how often an idle server wakes (nothing to watch)


@dataclass
class _Run:
    """The run in progress: its rig, the next sequence number, the cached answer to the last one."""

    number: int
    rig: Rig
    n_ticks: int
    dt_s: float
    ready: bytes
    next_seq: int = 0
    last_reply: bytes = b""
    last_command: np.ndarray = field(default_factory=lambda: np.zeros(ch.N_DOF))
    last_heard_s: float = 0.0
    ended: bool = False  # by the watchdog
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(wire.STATS_FIELDS, 0))

    @property
    def watched(self) -> bool:
        return not self.ended and 0 < self.next_seq < self.n_ticks


class RigServer:
    """Serves ``kind`` rigs on ``sock`` (bound) until interrupted; see the module docstring.
    ``ValueError`` (one line) for a kind that cannot be served."""

    def __init__(self, sock: socket.socket, *, kind: str = DEFAULT_KIND, realtime: bool = False, drop_fraction: float = 0.0,
                 seed: int = 0, ramp_to_rest_s: float = 1.0, log: Callable[[str], None] | None = None) -> None:
        servable(kind)
        self.sock, self.kind, self.realtime = sock, kind, realtime
        self.drop_fraction, self.ramp_to_rest_s = drop_fraction, ramp_to_rest_s
        self._rng = np.random.default_rng(seed)
        self._log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self._client: tuple[str, int] | None = None
        self._timeout_s = 0.0
        self._link = wire.Link(0.0, 0.0, wire.layout())  # the client's, from its HELLO
        self._run: _Run | None = None
        self._finished: dict[int, bytes] = {}  # the STATS of runs said BYE to (a lost STATS is asked for again)

    def serve(self, stop: Callable[[], bool] = lambda: False) -> None:
        """Serve until ``KeyboardInterrupt`` or ``stop()`` (asked between datagrams, at least every
        ``IDLE_POLL_S``); a run under way then is ramped to rest first."""
        means = realtime_means(cpu=0) if self.realtime else nullcontext({})
        with means as granted:
            if granted:
                self._log("rig-server: real-time means " + ", ".join(f"{k}={v:g}" for k, v in granted.items()))
            try:
                while not stop():
                    self._serve_once()
            finally:
                if self._run is not None and self._run.watched:
                    self._ramp_to_rest("the server was stopped")

    def _serve_once(self) -> None:
        run = self._run
        if run is not None and run.watched:
            wait_s = run.last_heard_s + self._timeout_s - time.monotonic()
            if wait_s <= 0:
                self._ramp_to_rest(f"no command for {self._timeout_s * 1e3:g} ms")
                return
        else:
            wait_s = IDLE_POLL_S
        self.sock.settimeout(wait_s)
        try:
            datagram, address = self.sock.recvfrom(wire.MAX_DATAGRAM)
        except TimeoutError:
            return
        try:
            kind, body = wire.kind_of(datagram)
            if kind == wire.HELLO:
                self._hello(body, address)
            elif address == self._client:
                self._dispatch(kind, body, address)
        except (wire.ProtocolError, UnicodeDecodeError) as exc:  # a foreign or damaged datagram: refused, the server goes on
            self.sock.sendto(wire.pack_refused(str(exc)), address)

    def _dispatch(self, kind: int, body: bytes, address: tuple[str, int]) -> None:
        if kind == wire.RESET:
            self._reset(wire.Reset.unpack(body), address)
        elif kind == wire.COMMAND:
            self._command(body, address)
        elif kind == wire.BYE:
            self._bye(wire.unpack_run(body), address)

    def _hello(self, body: bytes, address: tuple[str, int]) -> None:
        link = wire.Link.unpack(body)
        if link.channel_layout != wire.layout():
            self.sock.sendto(wire.pack_refused("channel layout differs from this server's: " + wire.layout().replace("\n", ", ")), address)
            return
        if self._run is not None and self._run.watched:
            self._ramp_to_rest(f"a new client ({address[0]}:{address[1]}) took over")
        self._client, self._link, self._timeout_s, self._run, self._finished = address, link, link.timeout_ms * 1e-3, None, {}
        self.sock.sendto(link.pack(wire.WELCOME), address)

    def _reset(self, reset: wire.Reset, address: tuple[str, int]) -> None:
        if self._run is not None and self._run.number == reset.run and self._run.next_seq == 0:
            self.sock.sendto(self._run.ready, address)  # READY was lost: the same answer again
            return
        if self._run is not None and self._run.watched:
            self._ramp_to_rest(f"run {reset.run} was started")
        try:
            config = RigConfig.model_validate_json(json.dumps({**json.loads(reset.rig_json), "kind": self.kind}))
            rig = build_served(self.kind, config, self._link.dt_s)
            rig.reset(seed=reset.seed, n_ticks=reset.n_ticks, initial_position=np.array(reset.initial_position))
        except (ValueError, ValidationError, ConfigError) as exc:
            self.sock.sendto(wire.pack_refused(f"run {reset.run}'s rig: {' '.join(str(exc).split())}"), address)
            return
        limits = rig.limits
        measurement = rig.read() if reset.n_ticks else np.full(ch.N_MEAS, np.nan)
        mask = sum(1 << k for k in limits.noisy_channels)
        ready = wire.Ready(reset.run, (limits.stroke_m, limits.load_cell_range_n, limits.accelerometer_range_ms2, limits.support_arm_m,
                                       limits.experimental_mass_kg, limits.experimental_inertia_kgm2), mask, measurement).pack()
        self._run = _Run(reset.run, rig, reset.n_ticks, self._link.dt_s, ready, last_command=np.array(reset.initial_position))
        self._log(f"rig-server: run {reset.run} from {address[0]}:{address[1]}: {reset.n_ticks} ticks")
        self.sock.sendto(ready, address)

    def _dropped(self) -> bool:
        if self.drop_fraction > 0 and self._rng.random() < self.drop_fraction:
            assert self._run is not None
            self._run.counts["dropped"] += 1
            return True
        return False

    def _command(self, body: bytes, address: tuple[str, int]) -> None:
        number, seq, command = wire.unpack_command(body)
        run = self._run
        if run is None or number != run.number or self._dropped():
            return
        if run.ended:
            reply = wire.pack_measurement(number, seq, wire.STATE_ENDED, np.full(ch.N_MEAS, np.nan))
        elif seq == run.next_seq and seq < run.n_ticks:
            run.rig.command(command)
            measurement = run.rig.read() if seq + 1 < run.n_ticks else np.full(ch.N_MEAS, np.nan)
            run.last_reply = reply = wire.pack_measurement(number, seq, wire.STATE_OK, measurement)
            run.last_command, run.next_seq = command, seq + 1
            run.counts["commands"] += 1
        elif seq + 1 == run.next_seq:
            run.counts["duplicates"] += 1
            reply = run.last_reply
        else:
            return
        run.last_heard_s = time.monotonic()
        if not self._dropped():
            self.sock.sendto(reply, address)
        if seq == 0 and run.counts["commands"] == 1 and run.counts["duplicates"] == 0:
            self._log(f"rig-server: run {number}: the first command came; ticking")

    def _bye(self, number: int, address: tuple[str, int]) -> None:
        run = self._run
        if run is not None and run.number == number:
            self._finished[number] = wire.pack_stats(number, run.counts)
            self._run = None
        if number in self._finished:
            self.sock.sendto(self._finished[number], address)

    def _ramp_to_rest(self, why: str) -> None:
        """The server's own watchdog: ramp the motors from the last set point to rest and end the run."""
        run = self._run
        assert run is not None
        n = max(1, round(self.ramp_to_rest_s / run.dt_s))
        self._log(f"rig-server: run {run.number} at tick {run.next_seq}: {why}; ramping the motors to rest over {n * run.dt_s:g} s")
        start_ns, dt_ns = time.perf_counter_ns(), round(run.dt_s * 1e9)
        for k in range(1, n + 1):
            if self.realtime:
                wait_until_ns(start_ns + k * dt_ns)
            run.rig.command(run.last_command * 0.5 * (1.0 + math.cos(math.pi * k / n)))
        run.ended = True
        run.counts["watchdog_ramps"] += 1


def bind(host: str, port: int) -> socket.socket:
    """A UDP socket bound to ``host:port`` (port 0: any free port)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, port))
    return sock


def build_served(kind: str, config: RigConfig, dt_s: float) -> Rig:
    """The local rig of a servable ``kind`` for ``config`` (``ValueError`` for another kind)."""
    rig = servable(kind).build(config, dt_s)
    assert isinstance(rig, Rig)  # a servable backend steps tick by tick
    return rig


def warm_up(kind: str) -> None:
    """Step a default rig of ``kind`` once, so that its compiled code is loaded before the first client."""
    rig = build_served(kind, RigConfig(kind=kind), 0.002)
    rig.reset(seed=0, n_ticks=2, initial_position=np.zeros(ch.N_DOF))
    rig.read()
    rig.command(np.zeros(ch.N_DOF))
