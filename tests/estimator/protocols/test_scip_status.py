"""SCIP status codes are named once (estimator.protocols.scip_status), and the codec, driver and emulator
use the names."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from estimator.protocols import scip_status
from estimator.protocols.scip import (
    LaserStatus,
    ScanStatus,
    ScipCommandError,
    Status,
    encode_kv_reply,
    encode_status,
    parse_command,
)

ROOT = Path(__file__).resolve().parents[3]
USERS = [path for folder, pattern in (("estimator/protocols", "scip*.py"), ("estimator/drivers", "scip*.py"),
                                      ("firmware_sim/scip", "*.py"))
         for path in sorted((ROOT / folder).glob(pattern))]
CODE = re.compile(r"[0-9][0-9A-Z]")


@pytest.mark.parametrize("codes", scip_status.ALL_CODES, ids=lambda c: c.__name__)
def test_every_code_is_two_characters_and_named_once_in_its_family(codes):
    values = [member.value for member in codes]
    assert all(CODE.fullmatch(v) for v in values) and len(set(values)) == len(values)


def test_the_command_families_leave_the_common_answers_alone():
    common = {m.value for m in Status}
    for codes in scip_status.ALL_CODES[1:]:
        assert not common & {m.value for m in codes}, codes.__name__


def test_a_name_is_its_code_on_the_wire():
    assert f"{Status.OK}" == "00" and Status.SCAN == "99" and encode_status(Status.SCAN) == b"99b"
    assert encode_kv_reply(b"PP", []) == b"PP\n00P\n\n"
    assert LaserStatus.ALREADY_ON == "02" and ScanStatus.END_BEFORE_START == "05"
    with pytest.raises(ScipCommandError) as refused:
        parse_command(b"XX")
    assert refused.value.status is Status.UNDEFINED and str(refused.value).endswith("(status 0E)")


@pytest.mark.parametrize("path", [p for p in USERS if p.name != "scip_status.py"], ids=lambda p: p.name)
def test_no_user_writes_a_bare_status_code(path):
    """The codec, the driver and the emulator name every code; a bare "00" or "0M" would be a second copy."""
    bare = [(node.lineno, node.value) for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and CODE.fullmatch(node.value)]
    assert bare == []
