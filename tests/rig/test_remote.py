"""``rig.kind: remote`` against an ``rtahs rig-server`` served from a thread of this process.

What docs/remote-rig.md promises and these tests check, each on 127.0.0.1:

* lock-step over UDP is the same run as the local simulated rig, bit for bit, also with 1 % of
  the tick datagrams dropped (each loss costs a resend of the same sequence number, counted on
  both sides and reported in the outcome's timing);
* a datagram of another protocol version is refused, in one line naming both versions;
* when commands stop, the server ramps its own motors to rest and answers later commands with
  ``STATE_ENDED``, which the controller takes as ``communication_lost``;
* a server that goes away mid-run trips ``communication_lost`` within the timeout and the model
  comes to rest;
* in real time the run reports the round-trip latency and its missed deadlines.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from rtahs import channels as ch
from rtahs.config import RigConfig
from rtahs.execution import run_free, run_stepped
from rtahs.rig import protocol as wire
from rtahs.rig.remote import CommunicationLost, RemoteRig, RigUnavailable
from rtahs.rig.server import RigServer, bind
from rtahs.rig.simulated import SimulatedRig

from control.helpers import DT, controller_config, free_vibration_plan, rig_config


class Served:
    """A ``RigServer`` on a free port of 127.0.0.1, in a thread, with the lines it logged."""

    def __init__(self, **options) -> None:
        self.sock = bind("127.0.0.1", 0)
        self.port = self.sock.getsockname()[1]
        self.lines: list[str] = []
        self.server = RigServer(self.sock, log=self.lines.append, **options)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.server.serve, args=(self._stop.is_set,), daemon=True)
        self._thread.start()

    def rig(self, base: RigConfig, timeout_ms: float = 2000.0, resend_ms: float = 1.0) -> RemoteRig:
        config = RigConfig.model_validate({**base.model_dump(), "kind": "remote",
                                           "remote": {"port": self.port, "timeout_ms": timeout_ms, "resend_ms": resend_ms}})
        return RemoteRig(config, DT)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()


@pytest.fixture
def served() -> Iterator[callable]:
    servers: list[Served] = []

    def start(**options) -> Served:
        servers.append(Served(**options))
        return servers[-1]

    yield start
    for server in servers:
        server.close()


def windy_free_vibration():
    """Free vibration with force feedback in the tunnel's VIV range: noise, buffeting, shedding."""
    plan = free_vibration_plan(15.0, 3.0, 0.005, initial_m=0.005, ramp_s=0.5, free_s=1.5, force_feedback=True)
    return plan, rig_config(tunnel=dict(wind_speed_m_s=1.8, turbulence_intensity=0.01))


def test_the_wire_format_round_trips():
    measurement = np.arange(ch.N_MEAS) * 0.1 + 1e-300
    body = wire.kind_of(wire.pack_measurement(7, 2**40, wire.STATE_OK, measurement))
    assert body[0] == wire.MEASUREMENT
    run, seq, state, back = wire.unpack_measurement(body[1])
    assert (run, seq, state) == (7, 2**40, wire.STATE_OK) and back.tobytes() == measurement.tobytes()
    reset = wire.Reset(3, 2**63, 500, (0.01, -0.02), '{"motor": {}}')
    assert wire.Reset.unpack(wire.kind_of(reset.pack())[1]) == reset
    link = wire.Link(0.002, 10.0, wire.layout())
    assert wire.Link.unpack(wire.kind_of(link.pack(wire.HELLO))[1]) == link
    assert wire.layout().split("\n")[-2:] == ["command_heave_m", "command_pitch_rad"]


def test_lock_step_is_the_local_run_bit_for_bit_also_with_one_percent_dropped(served):
    plan, rig = windy_free_vibration()
    controller = controller_config()
    local = run_free(plan, SimulatedRig(rig, DT), controller, seed=11)
    lossy = served(drop_fraction=0.01, seed=4)
    remote = run_stepped(plan, lossy.rig(rig), controller, seed=11)
    assert remote.status == local.status == "finished", remote.reason
    assert remote.record.tobytes() == local.record.tobytes()
    timing = remote.timing
    assert timing["remote_server_commands"] == plan.n_ticks
    assert timing["remote_server_dropped"] > 0  # ~1 % of 2 x 1000 datagrams: drawn, not assumed
    # every drop was made up by a resend of the same sequence number: a dropped reply is answered
    # again from the server's cache (a duplicate), a dropped command is simply received again
    assert timing["remote_resends"] >= timing["remote_server_dropped"]
    assert timing["remote_server_duplicates"] > 0
    assert timing["remote_lost"] == 0 and not remote.safety_events


def test_another_protocol_version_is_refused_in_one_line(served):
    server = served()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client:
        client.settimeout(2)
        client.sendto(struct.pack("<4sHB", wire.MAGIC, wire.VERSION + 1, wire.HELLO), ("127.0.0.1", server.port))
        kind, body = wire.kind_of(client.recv(wire.MAX_DATAGRAM))
    assert kind == wire.REFUSED
    assert wire.unpack_refused(body) == f"protocol version {wire.VERSION + 1}; this rtahs speaks version {wire.VERSION}"


def test_a_damaged_datagram_is_refused_and_the_server_goes_on(served):
    server = served()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client:
        client.settimeout(2)
        client.sendto(wire.Link(DT, 10.0, wire.layout()).pack(wire.HELLO)[:12], ("127.0.0.1", server.port))
        kind, body = wire.kind_of(client.recv(wire.MAX_DATAGRAM))
    assert kind == wire.REFUSED and wire.unpack_refused(body) == "a handshake body of 5 bytes; it takes 20"
    rig = server.rig(rig_config())
    rig.reset(seed=0, n_ticks=3, initial_position=np.zeros(2))  # still serving
    assert rig.end_run()["remote_server_commands"] == 0


def test_nobody_listening_is_a_rig_unavailable_error():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]  # bound, never answered
        config = RigConfig.model_validate({"kind": "remote", "remote": {"port": port, "timeout_ms": 10.0}})
        started = time.monotonic()
        with pytest.raises(RigUnavailable, match=f"rig server at udp 127.0.0.1:{port} did not answer the handshake within 5 s"):
            RemoteRig(config, DT).reset(seed=0, n_ticks=10, initial_position=np.zeros(2))
        assert 5.0 <= time.monotonic() - started < 7.0


def test_the_server_ramps_its_motors_to_rest_when_commands_stop(served):
    server = served(ramp_to_rest_s=0.2)
    rig = server.rig(rig_config(quiet=True), timeout_ms=50.0)
    rig.reset(seed=1, n_ticks=1000, initial_position=np.array([0.01, 0.0]))
    for _ in range(20):
        rig.command(np.array([0.01, 0.0]))
    time.sleep(0.3)  # no command for 300 ms: the watchdog (50 ms) ramps the motors over 0.2 s
    served_rig = server.server._run.rig
    # heave 10 mm before; the ramp's last set points (0) are still on their way (the motors' ~18 ms delay)
    assert abs(served_rig.state[0]["servo"][0, 0]) < 5e-4
    assert server.lines[2:] == ["rig-server: run 1 at tick 20: no command for 50 ms; ramping the motors to rest over 0.2 s"]
    with pytest.raises(CommunicationLost):
        rig.command(np.array([0.01, 0.0]))  # the run was ended: answered STATE_ENDED
    assert np.isnan(rig.read()).all()
    assert rig.end_run()["remote_server_watchdog_ramps"] == 1


def test_a_server_gone_mid_run_trips_communication_lost_within_the_timeout(served):
    plan, rig = windy_free_vibration()
    controller = controller_config()
    server = served()
    clock: dict[int, float] = {}

    def stop_serving_at_200(i: int) -> None:
        clock[i] = time.monotonic()
        if i == 200:
            server.close()  # the server stops answering (its thread ends, its socket closes)

    outcome = run_stepped(plan, server.rig(rig, timeout_ms=20.0), controller, seed=3, before_tick=stop_serving_at_200)
    assert outcome.status == "aborted" and outcome.trip_rule == "communication_lost"
    first = outcome.safety_events[0]
    assert first["time_s"] == pytest.approx(201 * DT)  # the stop takes effect at the next tick
    # milliseconds waited: past the timeout (20-30 ms on a quiet machine; the upper bound only says the
    # watchdog fired, not how fast a shared machine schedules it: wall-clock figures belong to the bench)
    assert 20.0 < first["value"] < 500.0 and first["limit"] == 20.0
    assert clock[201] - clock[200] < 0.2  # the loop went on at once
    # the controller ramps to rest (its command) over ramp_to_rest_s; there is no measurement since
    command = outcome.channel("command_heave_m")
    assert outcome.record.shape[0] == 201 + int(round(controller.safety.ramp_to_rest_s / DT))
    assert command[-1] == 0.0 and np.isnan(outcome.channel("measured_heave_m")[201:]).all()
    assert outcome.timing["remote_lost"] == 1


def test_real_time_reports_round_trip_latency_and_missed_deadlines(served):
    plan, rig = windy_free_vibration()
    controller = controller_config()
    server = served()
    outcome = run_stepped(plan, server.rig(rig), controller, seed=2, realtime=True)
    assert outcome.pacing == "realtime"
    timing = outcome.timing
    assert 0 < timing["remote_rtt_p50_us"] <= timing["remote_rtt_p99_us"] <= timing["remote_rtt_max_us"]
    assert "missed_deadlines" in timing and "late_p99_us" in timing
    assert {"rt_sched_fifo_priority", "rt_mlockall", "rt_gc_frozen", "rt_cpu"} <= set(timing)
    if outcome.status == "finished":  # a loaded machine may trip deadline_overrun; the bytes then differ by design
        assert outcome.record.tobytes() == run_free(plan, SimulatedRig(rig, DT), controller, seed=2).record.tobytes()
    else:
        assert outcome.trip_rule == "deadline_overrun"


def test_rig_remote_fields_are_bounded_in_one_line(tmp_path):
    from typer.testing import CliRunner

    from rtahs.cli import app

    campaign = tmp_path / "campaigns" / "c.yaml"
    campaign.parent.mkdir()
    campaign.write_text("name: c\nseed: 1\nrig: {kind: remote}\nsteps:\n  - {name: s, procedure: free_vibration}\n", encoding="utf-8")
    procedures = ["--procedures", str(Path(__file__).resolve().parents[2] / "procedures")]
    runner = CliRunner()
    port = runner.invoke(app, ["validate", str(campaign), *procedures, "--set", "rig.remote.port=70000"])
    assert port.exit_code == 2 and port.output.count("\n") == 1
    assert "rig.remote.port = 70000: must be <= 65535" in port.output
    resend = runner.invoke(app, ["validate", str(campaign), *procedures, "--set", "rig.remote.timeout_ms=5.0", "--set", "rig.remote.resend_ms=6.0"])
    assert resend.exit_code == 2 and "resend_ms (6) must be at most timeout_ms (5)" in resend.output
    simulated = runner.invoke(app, ["validate", str(campaign), *procedures, "--set", "rig.kind=simulated", "--set", "rig.remote.port=5"])
    assert simulated.exit_code == 2 and "rig.remote is only for a rig reached over the network (kind: remote; kind is 'simulated')" in simulated.output
    assert runner.invoke(app, ["validate", str(campaign), *procedures]).exit_code == 0
    drop = runner.invoke(app, ["rig-server", "--drop-fraction", "0.9"])
    assert (drop.exit_code, drop.output) == (2, "--drop-fraction 0.9: must be in [0, 0.5]\n")
    assert "remote" not in RigConfig().model_dump()  # unset: not in a run's inputs, run ids of other kinds unchanged


@pytest.mark.parametrize("kind", ["conventional", "remote", "replay", "vrths", "hardware"])
def test_a_kind_that_cannot_be_served_is_refused_in_one_line(kind):
    from typer.testing import CliRunner

    from rtahs.cli import app

    refused = CliRunner().invoke(app, ["rig-server", "--kind", kind, "--port", "0"])
    assert refused.exit_code == 2 and refused.output.count("\n") == 1
    assert refused.output == (f"--kind {kind!r} cannot be served; rtahs rig-server serves a rig stepped tick by tick that a campaign "
                              "may name and that is not itself networked nor has an interlock of its own: simulated\n")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock, pytest.raises(ValueError, match="cannot be served"):
        RigServer(sock, kind=kind)
