"""The command port of ``rover-onboard`` attacked from outside, against the emulated devices:

- a flood of 20,000 bad datagrams from a plain socket: the onboard reads and counts them by reason,
  and a good command sent by the ground's uplink right after gets its reply (the uplink sends it
  again when no reply comes in time, and would report it unanswered);
- the onboard stopped and started again with the same key (SIGTERM, a new process): every command
  the first one accepted is refused as old (its window was kept in OUT/replay_window.json), one
  signed command at 0xFFFFFFFF is refused as beyond the window and the next good one passes;
- ``command_host = "0.0.0.0"``: a warning names the exposure, and with ``command_from`` a command from
  another address (127.0.0.2) is refused (wrong_source);
- every socket the onboard and ``rover-bench devices`` open by default binds 127.0.0.1.
"""

from __future__ import annotations

import contextlib
import json
import random
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from bench.hil.onboard_config import onboard_tables, to_toml
from estimator.errors import PacketError
from estimator.protocols import telemetry as tm
from estimator.protocols.telemetry.commands import MAX_CMD_SEQ, encode_command
from estimator.protocols.telemetry.keys import load_key_file
from gse.link.uplink import Uplink
from tests import processes
from tests.devices import udp_listener
from tests.sockets import exposed, inet_sockets

pytestmark = pytest.mark.paced

ONBOARD = processes.script("rover-onboard")
FLOOD = 20_000
KEY = random.Random(20).randbytes(32)


def _config(tmp_path: Path, endpoints: dict, out: Path, send_to: str, **telemetry) -> Path:
    plan = {**endpoints["plan"], "moving_s": 120.0}   # drives on until the test stops it (SIGTERM)
    tables = onboard_tables(endpoints, out, wheels=tuple(endpoints["wheels"]), plan=plan, estimator={},
                            extra={"telemetry": {"send_to": [send_to], "command_port": 0,
                                                 "key_file": str(tmp_path / "command.key"), "tiles": False,
                                                 **telemetry}})
    path = tmp_path / f"onboard{len(list(tmp_path.glob('onboard*.toml')))}.toml"
    path.write_text(to_toml(tables), encoding="utf-8")
    return path


def _wait_port(out: Path, proc: subprocess.Popen, err: Path) -> tuple[str, int]:
    end = time.monotonic() + 90
    while not (out / "endpoints.json").exists():
        assert proc.poll() is None, err.read_text()
        assert time.monotonic() < end, "the onboard never wrote endpoints.json"
        time.sleep(0.1)
    host, _, port = json.loads((out / "endpoints.json").read_text())["command"].rpartition(":")
    return host, int(port)


def _replies(listener, seen: int) -> tuple[list[tm.Packet], int]:
    got = []
    datagrams = listener.datagrams[seen:]
    for d in datagrams:
        try:
            p = tm.decode_packet(d)
        except PacketError:
            continue
        if p.name == "command_reply":
            got.append(p)
    return got, seen + len(datagrams)


def _answer(listener, uplink: Uplink, seq: int, timeout_s: float = 60.0) -> tm.Packet | None:
    """The reply to command ``seq``, resending through the uplink's own timeout; None once it reports the
    command unanswered."""
    seen, end = 0, time.monotonic() + timeout_s
    while time.monotonic() < end:
        replies, seen = _replies(listener, seen)
        for p in replies:
            uplink.answered(p.values)
            if p["cmd_seq"] == seq:
                return p
        notes = uplink.overdue()
        if any(n.startswith(f"ack_alarm seq {seq}: NO REPLY") for n in notes):
            return None
        time.sleep(0.05)
    raise AssertionError(f"neither a reply to seq {seq} nor the uplink's report within {timeout_s} s")


def _flood(port: tuple[str, int], replayable: list[bytes]) -> None:
    """FLOOD bad datagrams from one plain socket: noise, truncated and bad-tag commands, replays."""
    rnd = random.Random(7)
    good = encode_command("ack_alarm", 5, KEY, {"alarm_id": tm.ALL_ALARMS})
    forged = encode_command("ack_alarm", 10**9, bytes(range(32)), {"alarm_id": tm.ALL_ALARMS})
    kinds = [lambda: rnd.randbytes(rnd.randrange(1, 120)), lambda: good[:rnd.randrange(1, len(good))],
             lambda: forged, lambda: rnd.choice(replayable)]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in range(FLOOD):
            s.sendto(kinds[i % len(kinds)](), port)


def _stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)


def test_a_flood_a_restart_and_an_exposed_port_leave_the_command_link_working_and_counted(tmp_path):
    (tmp_path / "command.key").write_text(KEY.hex() + "\n")
    (tmp_path / "command.key").chmod(0o600)
    ring = load_key_file(tmp_path / "command.key")
    out, err_path = tmp_path / "out", tmp_path / "onboard.err"
    with contextlib.ExitStack() as stack:
        ground = stack.enter_context(udp_listener())
        devices, endpoints = stack.enter_context(processes.devices("--scenario", "ramp_pitch"))
        err = stack.enter_context(err_path.open("w", encoding="utf-8"))
        config = _config(tmp_path, endpoints, out, ground.address)
        onboard = stack.enter_context(processes.child([ONBOARD, "--config", str(config)], stderr=err))
        port = _wait_port(out, onboard, err_path)
        sockets = inet_sockets(onboard.pid) + inet_sockets(devices.pid)
        assert sockets and not exposed([onboard.pid, devices.pid]), [str(s) for s in sockets]

        uplink = stack.enter_context(contextlib.closing(Uplink(ring, f"{port[0]}:{port[1]}", first_seq=1000,
                                                               reply_timeout_s=3.0, tries=8)))
        for _ in range(3):
            seq, _ = uplink.send("ack_alarm", alarm_id=tm.ALL_ALARMS)
            reply = _answer(ground, uplink, seq)
            assert reply is not None and reply["accepted"] == 1
        accepted = list(uplink.sent_packets)

        t0 = time.monotonic()
        _flood(port, accepted)
        flood_s = time.monotonic() - t0
        seq, _ = uplink.send("ack_alarm", alarm_id=tm.ALL_ALARMS)
        reply = _answer(ground, uplink, seq)
        answered_s = time.monotonic() - t0 - flood_s
        assert reply is not None and reply["accepted"] == 1, "the good command after the flood got no reply"
        tries = 1 + uplink.resent
        _stop(onboard)
        first = json.loads((out / "summary.json").read_text())["telemetry"]
        window = json.loads((out / "replay_window.json").read_text())

        # the same onboard again (a new process, the same key and output folder), now on every interface
        (out / "endpoints.json").unlink()
        _, endpoints = stack.enter_context(processes.devices("--scenario", "ramp_pitch"))
        config = _config(tmp_path, endpoints, out, ground.address, command_host="0.0.0.0",
                         command_from=["127.0.0.1"])
        again = stack.enter_context(processes.child([ONBOARD, "--config", str(config)], stderr=err))
        port = ("127.0.0.1", _wait_port(out, again, err_path)[1])
        seen = len(ground.datagrams)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for raw in uplink.sent_packets:                          # every command the first run took
                s.sendto(raw, port)
                time.sleep(0.05)
            s.sendto(encode_command("ack_alarm", MAX_CMD_SEQ, ring, {"alarm_id": tm.ALL_ALARMS}), port)
            time.sleep(0.05)
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
                other.bind(("127.0.0.2", 0))
                other.sendto(encode_command("ack_alarm", uplink.next_seq, ring, {"alarm_id": 1}), port)
            time.sleep(0.05)
            s.sendto(encode_command("ack_alarm", uplink.next_seq, ring, {"alarm_id": tm.ALL_ALARMS}), port)
            want = len(uplink.sent_packets) + 3
            end = time.monotonic() + 60
            while len(_replies(ground, seen)[0]) < want and time.monotonic() < end:
                time.sleep(0.1)
        replies = _replies(ground, seen)[0]
        _stop(again)
    second = json.loads((out / "summary.json").read_text())["telemetry"]
    log = err_path.read_text(encoding="utf-8")
    reasons = [(p["cmd_seq"], tm.REJECT_REASONS[p["reason"]]) for p in replies]
    sent = [tm.peek_command(raw)[1] for raw in uplink.sent_packets]
    assert reasons == [(s, "old_sequence") for s in sent] + [
        (MAX_CMD_SEQ, "sequence_out_of_window"), (uplink.next_seq, "wrong_source"),
        (uplink.next_seq, "none")], reasons
    assert "is not on loopback (telemetry.command_host='0.0.0.0')" in log and "Traceback" not in log

    read = first["command_datagrams"]
    assert read == first["commands_accepted"] + first["commands_rejected"]
    assert first["commands_accepted"] == 4 and window["keys"]["0"]["last_seq"] == sent[-1]
    assert set(first["commands_rejected_by_reason"]) <= {
        "truncated", "bad_length", "malformed", "unknown_apid", "bad_tag", "old_sequence", "unknown_key"}
    # each datagram sent is read or counted dropped by the system: 3 commands, the flood, the good one's sends
    assert read + first["command_datagrams_dropped"] == 3 + FLOOD + tries
    assert first["commands_rejected_by_reason"].get("bad_tag", 0) > 0
    assert first["commands_rejected_by_reason"].get("old_sequence", 0) > 0
    assert len(first["rejected"]) <= first["listed_max"] and first["replies_suppressed"] > 0
    assert second["commands_rejected_by_reason"] == {"old_sequence": len(sent), "sequence_out_of_window": 1,
                                                     "wrong_source": 1}
    print(f"flood of {FLOOD} sent in {flood_s:.2f} s; the onboard read {read - 4} of them, the system "
          f"dropped {first['command_datagrams_dropped']} "
          f"({first['commands_rejected_by_reason']}), answered {read - 4 - first['replies_suppressed']} "
          f"refusals; the good command after it answered after {tries} send(s), {answered_s:.1f} s")
