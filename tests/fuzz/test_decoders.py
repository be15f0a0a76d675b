"""Every decoder and deframer under fuzz (the targets of tools/fuzzing/targets.py): any byte string, and
seeded mutations of valid frames and files (bit flips, truncation, splices, repeats, tokens, extreme
numbers), gives values or the decoder's own error, never another exception and never a hang (a deadline
per input). Derandomised and without a database, so that CI sees the same inputs every run; ``make fuzz``
runs the same targets for 100,000 inputs each."""

from __future__ import annotations

import random
import sys
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
from fuzzing.mutate import OPS, mutate
from fuzzing.targets import TARGETS, Target, bytes_frame, frame_bytes, pieces

DEADLINE = timedelta(seconds=10)
"""Per input: far above any decode (milliseconds) on a loaded machine, far below a hang."""


def inputs(target: Target) -> st.SearchStrategy[bytes]:
    """A seed as it is, a mutation of seeds (drawn by hypothesis, so it shrinks and replays), or noise."""
    seeds = target.seed_inputs()
    mutated = st.randoms(use_true_random=False).map(
        lambda rng: mutate(rng, seeds, target.tokens, target.max_len))
    return st.one_of(st.sampled_from(seeds), mutated, st.binary(max_size=256))


@pytest.mark.parametrize("name", list(TARGETS))
def test_any_input_gives_values_or_the_decoders_own_error(name):
    target = TARGETS[name]

    @settings(max_examples=target.ci_examples, derandomize=True, database=None, deadline=DEADLINE,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(inputs(target))
    def check(data: bytes) -> None:
        target.check(data)

    for seed in target.seed_inputs():  # warm up (first imports) outside the deadline
        target.check(seed)
    check()


def test_the_seeds_are_valid_inputs_of_each_decoder():
    """A seed that its decoder refuses outright would leave the mutations at the first check."""
    from estimator.protocols import motors, scip
    from estimator.protocols.telemetry import decode_datagram

    assert all(isinstance(scip.decode_reply(b), scip.ScanReply | scip.ScipReply)
               for b in TARGETS["scip_decode_reply"].seed_inputs())
    kinds = [type(motors.decode_motor(bytes_frame(b))).__name__ for b in TARGETS["motor_frame"].seed_inputs()]
    assert kinds[:3] == ["BusSync", "TiltCommand", "TiltStatus"]
    assert all(decode_datagram(b) for b in TARGETS["telemetry_datagram"].seed_inputs())
    for name in ("scip_parse_command", "amu_frame", "amu_text_line", "command_packet", "scenario_file"):
        TARGETS[name].check(TARGETS[name].seed_inputs()[0])
        TARGETS[name].run(TARGETS[name].seed_inputs()[0])  # the first seed of each decodes cleanly


def test_mutations_are_a_function_of_the_seed():
    seeds = TARGETS["slcan_decode"].seed_inputs()
    one = [mutate(random.Random(5), seeds) for _ in range(200)]
    assert one == [mutate(random.Random(5), seeds) for _ in range(200)]
    rng = random.Random(1)
    assert len({mutate(rng, seeds) for _ in range(200)}) > 150  # they do vary
    assert all(len(op(random.Random(i), b"abc", seeds, ())) >= 0 for i, op in enumerate(OPS))


def test_pieces_and_frames_round_trip():
    data = bytes(range(256)) * 3
    assert b"".join(pieces(data)) == data and len(pieces(data)[0]) == 1
    from estimator.protocols.slcan import CanFrame

    frames = (CanFrame(0x41, b"\x01\x02"), CanFrame(0x1ABCDE, b"", True),
              CanFrame(0x7FF, dlc=3, is_remote=True))
    for frame in frames:
        assert bytes_frame(frame_bytes(frame)) == frame
