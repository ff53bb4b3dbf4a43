"""``rig.kind: remote``: the Rig protocol over UDP to an ``rtahs rig-server`` (docs/remote-rig.md).

Per tick the loop calls ``read()`` (the measurement the last reply carried: no traffic) and
``command()``, which sends the tick's set point with its sequence number and waits for the
server's reply, the measurement of the next tick. An unanswered command is sent again, with the
same sequence number, every ``rig.remote.resend_ms``; the server answers a repeated sequence
number from its cache without stepping the rig again, so a lost datagram in either direction
costs a resend and changes no number. When no reply has come ``rig.remote.timeout_ms`` after the
first send, ``command`` raises ``CommunicationLost`` (the loop trips ``communication_lost`` and
ramps to rest); from then on the link is given up for the run: ``read`` returns NaN (there is
no measurement) and ``command`` sends nothing, while the server, whose commands stopped, ramps
its motors to rest itself.

The physical configuration of each run (the ``rig:`` block, ``kind`` and ``remote`` left out)
travels with its ``RESET``: a server that simulates builds its rig from it, so a run on a remote
simulated rig is the same run as on the local one.
"""

from __future__ import annotations

import json
import socket
import time

import numpy as np

from rtahs import channels as ch
from rtahs.config import RemoteConfig, RigConfig
from rtahs.rig import protocol as wire
from rtahs.rig.base import RigLimits

CONNECT_TIMEOUT_S = 5.0  # how long HELLO, RESET and BYE wait for their answer (the server builds a rig on RESET)
CONNECT_RESEND_S = 0.05  # and how often they are sent again meanwhile


class CommunicationLost(Exception):
    """No reply to a tick's command within the timeout (``waited_ms`` > ``timeout_ms``)."""

    def __init__(self, seq: int, waited_ms: float, timeout_ms: float) -> None:
        super().__init__(f"no reply to command {seq} in {waited_ms:.1f} ms (timeout {timeout_ms:g} ms)")
        self.waited_ms = waited_ms
        self.timeout_ms = timeout_ms


class RigUnavailable(RuntimeError):
    """The rig server did not answer a handshake, refused it, or answered another protocol."""


def _rig_json(config: RigConfig) -> str:
    """The run's physical rig configuration as the server receives it (no ``kind``, no ``remote``)."""
    return json.dumps(config.model_dump(mode="json", exclude={"kind", "remote"}), sort_keys=True)


class RemoteRig:
    """The controller's side of a remote rig: one UDP socket to ``rig.remote.host:port``."""

    kind = "remote"
    channels = ch.MEASUREMENT_CHANNELS

    def __init__(self, config: RigConfig, dt_s: float) -> None:
        self.config = config
        self.remote = config.remote or RemoteConfig()
        self.dt_s = dt_s
        self.limits = RigLimits.from_config(config)  # until the server's READY says its own
        self._socket: socket.socket | None = None
        self._run = 0
        self._seq = 0
        self._lost = False
        self._measurement = np.full(ch.N_MEAS, np.nan)
        self._round_trip_ns: list[int] = []
        self._resends = 0
        self._stale_replies = 0

    # --- the link ------------------------------------------------------------------------
    def _address(self) -> str:
        return f"{self.remote.host}:{self.remote.port}"

    def _exchange(self, datagram: bytes, answers: tuple[int, ...], timeout_s: float, what: str) -> tuple[int, bytes]:
        """Send ``datagram`` (again every resend interval) until a message of a type in
        ``answers`` arrives; ``RigUnavailable`` after ``timeout_s`` or on a ``REFUSED``."""
        assert self._socket is not None
        deadline = time.monotonic() + timeout_s
        while True:
            self._send(datagram)
            try:
                kind, body = self._receive(min(CONNECT_RESEND_S, max(deadline - time.monotonic(), 1e-4)))
            except TimeoutError:
                if time.monotonic() >= deadline:
                    raise RigUnavailable(f"rig server at udp {self._address()} did not answer {what} within {timeout_s:g} s") from None
                continue
            if kind == wire.REFUSED:
                raise RigUnavailable(f"rig server at udp {self._address()} refused {what}: {wire.unpack_refused(body)}")
            if kind in answers:
                return kind, body

    def _send(self, datagram: bytes) -> None:
        """Send one datagram; an earlier one's "port unreachable" (nobody listens) is as silence."""
        assert self._socket is not None
        try:
            self._socket.send(datagram)
        except ConnectionRefusedError:
            pass

    def _receive(self, timeout_s: float) -> tuple[int, bytes]:
        """The next datagram of this protocol within ``timeout_s`` (``TimeoutError`` otherwise)."""
        assert self._socket is not None
        self._socket.settimeout(timeout_s)
        try:
            datagram = self._socket.recv(wire.MAX_DATAGRAM)
        except ConnectionRefusedError:  # ICMP port unreachable: nobody listens (yet); as silence
            raise TimeoutError from None
        try:
            return wire.kind_of(datagram)
        except wire.ProtocolError as exc:
            raise RigUnavailable(f"rig server at udp {self._address()}: {exc}") from None

    def _connect(self) -> None:
        """Open the socket and shake hands: same protocol version, channel layout and tick."""
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.connect((self.remote.host, self.remote.port))
        except OSError as exc:
            raise RigUnavailable(f"rig server at udp {self._address()}: {exc.strerror or exc}") from None
        hello = wire.Link(self.dt_s, self.remote.timeout_ms, wire.layout())
        _, body = self._exchange(hello.pack(wire.HELLO), (wire.WELCOME,), CONNECT_TIMEOUT_S, "the handshake")
        welcome = wire.Link.unpack(body)
        if welcome.channel_layout != hello.channel_layout or welcome.dt_s != self.dt_s:
            raise RigUnavailable(f"rig server at udp {self._address()} serves another channel layout or tick ({welcome.dt_s:g} s)")

    # --- the Rig protocol ------------------------------------------------------------------
    def reset(self, *, seed: int, n_ticks: int, initial_position: np.ndarray) -> None:
        """Start a run on the server (``RESET``); its ``READY`` brings the limits and tick 0."""
        if self._socket is None:
            self._connect()
        self._run += 1
        self._seq, self._lost = 0, False
        self._round_trip_ns, self._resends, self._stale_replies = [], 0, 0
        reset = wire.Reset(self._run, seed, n_ticks, tuple(float(x) for x in initial_position), _rig_json(self.config))
        while True:
            _, body = self._exchange(reset.pack(), (wire.READY,), CONNECT_TIMEOUT_S, f"run {self._run}'s RESET")
            ready = wire.Ready.unpack(body)
            if ready.run == self._run:
                break
        noisy = tuple(k for k in range(ch.N_MEAS) if ready.noisy_mask >> k & 1)
        self.limits = RigLimits(*ready.limits, noisy_channels=noisy)
        self._measurement = ready.measurement

    def read(self) -> np.ndarray:
        """The measurement of the current tick (the last reply's), NaN once the link is lost."""
        return self._measurement.copy()

    def command(self, command: np.ndarray) -> None:
        """Send the tick's set point and wait for the next tick's measurement (module docstring)."""
        if self._lost:
            return
        assert self._socket is not None
        seq = self._seq
        datagram = wire.pack_command(self._run, seq, np.asarray(command, dtype=np.float64))
        resend_ns, timeout_ns = int(self.remote.resend_ms * 1e6), int(self.remote.timeout_ms * 1e6)
        sent = time.perf_counter_ns()
        self._send(datagram)
        next_send = sent + resend_ns
        while True:
            now = time.perf_counter_ns()
            if now - sent > timeout_ns:
                self._give_up()
                raise CommunicationLost(seq, (now - sent) / 1e6, self.remote.timeout_ms)
            try:
                kind, body = self._receive(max(min(next_send, sent + timeout_ns) - now, 1000) / 1e9)
            except TimeoutError:
                if time.perf_counter_ns() >= next_send:
                    self._send(datagram)
                    self._resends += 1
                    next_send += resend_ns
                continue
            if kind != wire.MEASUREMENT:
                continue
            run, answered, state, measurement = wire.unpack_measurement(body)
            if run != self._run or answered != seq:
                self._stale_replies += 1  # a late answer to an earlier resend: already used
                continue
            if state == wire.STATE_ENDED:  # the server heard no command for timeout_ms: the gap was at least that
                waited_ms = (time.perf_counter_ns() - sent) / 1e6
                self._give_up()
                raise CommunicationLost(seq, max(waited_ms, self.remote.timeout_ms), self.remote.timeout_ms)
            self._round_trip_ns.append(time.perf_counter_ns() - sent)
            self._measurement = measurement
            self._seq = seq + 1
            return

    def _give_up(self) -> None:
        self._lost = True
        self._measurement = np.full(ch.N_MEAS, np.nan)

    def end_run(self) -> dict[str, float]:
        """Say ``BYE`` and return the link's statistics for run.json's ``timing``: round-trip
        p50/p99/max (microseconds, command sent to its measurement received), resends, stale
        replies, and the server's counts (``remote_server_*``: commands applied, duplicates
        answered again, datagrams it dropped on purpose, watchdog ramps), when it still answers."""
        rtt = np.asarray(self._round_trip_ns, dtype=np.float64) / 1e3
        stats: dict[str, float] = {"remote_resends": float(self._resends), "remote_stale_replies": float(self._stale_replies),
                                   "remote_lost": float(self._lost)}
        if rtt.size:
            stats.update(remote_rtt_p50_us=float(np.percentile(rtt, 50)), remote_rtt_p99_us=float(np.percentile(rtt, 99)),
                         remote_rtt_max_us=float(rtt.max()))
        try:
            _, body = self._exchange(wire.pack_bye(self._run), (wire.STATS,), self.remote.timeout_ms * 1e-3 if self._lost else CONNECT_TIMEOUT_S,
                                     "BYE")
        except RigUnavailable:
            return stats
        finally:
            self._close()
        run, counts = wire.unpack_stats(body)
        if run == self._run:
            stats.update({f"remote_server_{name}": float(value) for name, value in counts.items()})
        return stats

    def _close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
