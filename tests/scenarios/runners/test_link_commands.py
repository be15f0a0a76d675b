"""A scenario's scheduled commands through the run's link, on real UDP sockets with a stand-in onboard: each
command leaves when due (counted from the plan's origin), signed with the run's key, through the command
relay (where an uplink delay holds it), and the reply the onboard sends back is matched to it, counted in
the metrics, in result.json's telemetry summary and in the recording."""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest

from estimator.protocols import recording as rc
from estimator.protocols.recording import read_recording
from estimator.protocols.telemetry import CommandGate, decode_command, encode_packet, load_key_file
from estimator.protocols.telemetry.gate import signing_secret
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from scenarios.format.commands import ScheduledCommand
from scenarios.runners.link import ENDPOINTS_FILE, KEY_FILE, SCHEDULED_COMMAND, RunLink, write_key
from scenarios.runners.link_commands import metrics_of

ACK_ALL = {"alarm_id": 0xFFFF}
WAIT_S = 30.0
"""Generous bound on any wait of these tests (a loaded 2-core machine)."""


class StandInOnboard:
    """Takes commands on its own port as the onboard's CommandGate does and answers each on the downlink."""

    def __init__(self, key_path, recorder: tuple[str, int], refuse: frozenset[str] = frozenset()) -> None:
        self.ring = load_key_file(key_path)
        self.gate = CommandGate(self.ring)
        self.recorder, self.refuse = recorder, refuse
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.taken: list[tuple[str, int, float]] = []
        self._stop = threading.Event()
        self._seq = 0
        self._thread = threading.Thread(target=self._serve, name="stand-in-onboard", daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(2048)
            except TimeoutError:
                continue
            cmd = self.gate.check(data)
            self.taken.append((cmd.name, cmd.cmd_seq, time.monotonic()))
            refused = cmd.name in self.refuse
            values = {"command_apid": cmd.apid, "cmd_seq": cmd.cmd_seq, "accepted": int(not refused),
                      "reason": 6 if refused else 0, "rejected_total": int(refused),
                      "detail": "wheels are not held" if refused else ""}
            self._seq += 1
            packet = encode_packet("command_reply", 10.0 + self._seq, values, self._seq,
                                   signing_secret(self.ring))
            self.sock.sendto(packet, self.recorder)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


def _address(endpoint: str) -> tuple[str, int]:
    host, port = endpoint.rsplit(":", 1)
    return host, int(port)


def _wait(condition, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


@pytest.fixture
def rig(tmp_path):
    """A run link with its key and an uplink delay of 0.4 s from 0 to 5 s, a stand-in onboard, a sim clock."""
    link = RunLink(tmp_path, "commands")
    key = write_key(tmp_path / KEY_FILE)
    link.use_key_file(key)
    onboard = StandInOnboard(key, _address(link.onboard_send_to[0]), refuse=frozenset({"resume"}))
    (tmp_path / "onboard").mkdir()
    (tmp_path / "onboard" / ENDPOINTS_FILE).write_text(
        json.dumps({"command": f"127.0.0.1:{onboard.address[1]}"}), encoding="utf-8")
    plan = FaultPlan([FaultEvent(target="link", kind="uplink_delay", delay_s=0.4, duration_s=5.0)], seed=1)
    plan.arm(0.0)
    clock = {"now": 0.0, "origin": None}
    assert link.use_faults(plan, lambda: clock["now"])
    yield link, onboard, clock, tmp_path
    onboard.close()
    link.close()


def test_commands_leave_when_due_through_the_relay_and_each_reply_is_matched(rig):
    link, onboard, clock, out = rig
    commands = [ScheduledCommand(at_s=6.0, command="ack_alarm", fields=ACK_ALL),
                ScheduledCommand(at_s=1.0, command="ack_alarm", fields=ACK_ALL, note="in the delay"),
                ScheduledCommand(at_s=7.0, command="resume")]
    assert link.use_commands(commands, lambda: clock["now"], lambda: clock["origin"])
    link.watch(lambda: clock["now"], lambda t0: [], 10.0)
    clock["now"] = 3.0
    time.sleep(0.3)
    assert onboard.taken == [], "nothing is sent before the plan's origin"
    clock["origin"] = 0.5
    clock["now"] = 1.6            # the second command (at 1.0 after the origin at 0.5) is due, in the delay
    _wait(lambda: len(onboard.taken) == 1, "the delayed command")
    clock["now"] = 7.2            # the delay has ended; the first command (6.0 + 0.5) is due, not the third
    _wait(lambda: len(onboard.taken) == 2, "the prompt command")
    time.sleep(0.2)
    assert len(onboard.taken) == 2
    clock["now"] = 8.0
    _wait(lambda: len(onboard.taken) == 3, "the third command")
    _wait(lambda: not link.commands.waiting, "the replies")
    link.stop_watch()
    metrics = link.command_metrics()
    assert metrics["commands_scheduled"] == metrics["commands_sent"] == metrics["commands_answered"] == 3
    assert [metrics[f"commands_{k}"] for k in ("accepted", "refused", "unanswered")] == [2, 1, 0]
    assert metrics["command_held_max_s"] >= 0.4 - 1e-3, "the command in the window waited out the delay"
    assert metrics["command_held_min_s"] < 0.4, "the commands after it were not delayed"
    assert 0.0 <= metrics["command_reply_max_s"] < WAIT_S
    report = link.telemetry_summary()["commands"]
    assert [(r["index"], r["command"]) for r in report] == [(0, "ack_alarm"), (1, "ack_alarm"), (2, "resume")]
    first, second, third = report
    assert second["due_s"] == pytest.approx(1.5) and first["due_s"] == pytest.approx(6.5)
    assert second["held_s"] >= 0.4 - 1e-3 and second["note"] == "in the delay"
    in_time_order = [r["cmd_seq"] for r in (second, first, third)]
    assert in_time_order == [s for _, s, _ in onboard.taken], "sent in the order they were due"
    assert first["reply"]["accepted"] and first["reply"]["reason"] == "none"
    assert not third["reply"]["accepted"] and third["reply"]["reason"] == "not_applicable"
    assert third["reply"]["detail"] == "wheels are not held"
    link.close()
    recording = read_recording(out / "recording.mcap")
    sent = [decode_command(m.data, onboard.ring) for m in recording.topic(rc.COMMANDS)]
    assert [(c.name, c.cmd_seq) for c in sent] == [(n, s) for n, s, _ in onboard.taken]
    records = [recording.metadata[k] for k in sorted(recording.metadata) if k.startswith(SCHEDULED_COMMAND)]
    assert [json.loads(r["cmd_seq"]) for r in records] == [r["cmd_seq"] for r in report]
    assert json.loads(records[2]["reply"])["reason"] == "not_applicable"


def test_a_run_without_commands_has_their_metrics_all_zero(tmp_path):
    link = RunLink(tmp_path, "no_commands")
    try:
        assert not link.use_commands((), lambda: 0.0, lambda: 0.0)
        assert link.command_metrics() == metrics_of(())
        assert link.command_metrics()["commands_scheduled"] == 0
        assert "commands" not in link.telemetry_summary()
    finally:
        link.close()
