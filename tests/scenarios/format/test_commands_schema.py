"""``[[commands]]`` in scenario files: each command's time, name and fields checked against the interface
document's command kinds, problems reported with the rest of the file's (naming the key and what is
allowed), the JSON Schema saying the same, and refused in direct mode (a direct run opens no command port)."""

from __future__ import annotations

import pytest
from jsonschema import Draft202012Validator

from estimator.errors import ConfigError
from estimator.protocols.telemetry import ALL_ALARMS
from scenarios.format.commands import COMMANDS, ScheduledCommand
from scenarios.format.loader import ScenarioFileError, loads_scenario
from scenarios.format.schema_json import scenario_json_schema

HEAD = '[scenario]\nname = "c"\nduration_s = 10\nmode = "{mode}"\n'
ACK = '[[commands]]\nat_s = 2.5\ncommand = "ack_alarm"\nfields = {{ alarm_id = {alarm} }}\n'
STOP = '[[commands]]\nat_s = 1\ncommand = "stop_wheels"\nnote = "hold"\n'


def problems(text: str) -> dict[str, str]:
    """The problems of a refused scenario text, by key."""
    with pytest.raises(ScenarioFileError) as info:
        loads_scenario(text)
    return dict(info.value.problems)


def test_commands_are_parsed_in_file_order_with_their_fields():
    scn = loads_scenario(HEAD.format(mode="hil") + ACK.format(alarm=ALL_ALARMS) + STOP)
    assert scn.commands == (ScheduledCommand(at_s=2.5, command="ack_alarm", fields={"alarm_id": ALL_ALARMS}),
                            ScheduledCommand(at_s=1.0, command="stop_wheels", note="hold"))
    assert scn.commands[0].as_dict() == {"at_s": 2.5, "command": "ack_alarm", "fields": {"alarm_id": 65535}}
    assert loads_scenario(HEAD.format(mode="hil")).commands == ()


def test_the_commands_are_the_interface_documents():
    assert set(COMMANDS) == {"ack_alarm", "stop_wheels", "resume", "set_scanning", "new_reference"}


def test_bad_commands_name_the_key_and_what_is_allowed_with_every_other_problem():
    text = (HEAD.format(mode="hil") + '[rover]\nspeed_m_s = 9\n' + ACK.format(alarm=1)
            + '[[commands]]\nat_s = 1\ncommand = "launch"\n'
            + ACK.format(alarm=70000)
            + '[[commands]]\nat_s = 1\ncommand = "ack_alarm"\n'
            + '[[commands]]\nat_s = 1\ncommand = "set_scanning"\nfields = { on = 1, off = 0 }\n'
            + '[[commands]]\nat_s = -1\ncommand = "resume"\ncolour = "red"\n'
            + '[[commands]]\ncommand = "resume"\nfields = { x = true }\n'
            + '[[commands]]\nat_s = 1\ncommand = "resume"\nfields = 3\n')
    found = problems(text)
    assert "rover.speed_m_s" in found
    assert not any(key.startswith("commands[0]") for key in found), "a good command is no problem"
    assert "'launch' is not a valid choice; allowed: 'ack_alarm', 'stop_wheels', 'resume'" in found[
        "commands[1].command"]
    assert "70000 is outside 0..65535" in found["commands[2].fields.alarm_id"]
    assert "missing: ack_alarm needs alarm_id (an integer 0..65535)" in found["commands[3].fields.alarm_id"]
    assert "unknown field of set_scanning; allowed: on" in found["commands[4].fields.off"]
    assert "allowed 0 <= value <= 3600" in found["commands[5].at_s"]
    assert "unknown key; valid keys: at_s, command, fields, note" in found["commands[5].colour"]
    assert "missing required key" in found["commands[6].at_s"]
    assert "expected an integer" in found["commands[6].fields"]
    assert "expected a table of the command's fields" in found["commands[7].fields"]


def test_commands_must_be_an_array_of_tables():
    found = problems('commands = "ack_alarm"\n' + HEAD.format(mode="hil"))
    assert "expected an array of tables [[commands]]" in found["commands"]


def test_commands_are_refused_in_direct_mode_naming_why():
    found = problems(HEAD.format(mode="direct") + ACK.format(alarm=0) + STOP)
    assert set(found) == {"commands[0]", "commands[1]"}
    why = found["commands[0]"]
    assert "only mode = \"hil\" runs" in why and "opens no command port" in why
    hil = loads_scenario(HEAD.format(mode="hil") + STOP)
    with pytest.raises(ScenarioFileError, match="commands\\[0\\]"):
        loads_scenario(HEAD.format(mode="hil") + STOP, mode="direct")  # --mode direct
    with pytest.raises(ConfigError, match="a direct run opens no command port"):
        hil.with_overrides(mode="direct")


def test_a_command_built_in_code_is_checked_too():
    with pytest.raises(ConfigError, match=r"fields\.alarm_id: missing"):
        ScheduledCommand(at_s=1.0, command="ack_alarm")
    with pytest.raises(ConfigError, match="command: 'fly' is not a valid choice"):
        ScheduledCommand(at_s=1.0, command="fly")


@pytest.mark.parametrize(("command", "ok"), [
    ({"at_s": 1, "command": "ack_alarm", "fields": {"alarm_id": 65535}}, True),
    ({"at_s": 1, "command": "resume"}, True),
    ({"at_s": 1, "command": "ack_alarm", "fields": {"alarm_id": 65536}}, False),
    ({"at_s": 1, "command": "ack_alarm"}, False),
    ({"at_s": 1, "command": "set_scanning", "fields": {"on": 1, "off": 0}}, False),
    ({"at_s": 1, "command": "fly"}, False),
    ({"command": "resume"}, False),
])
def test_the_json_schema_says_the_same(command, ok):
    validator = Draft202012Validator(scenario_json_schema())
    data = {"scenario": {"name": "c", "duration_s": 10}, "commands": [command]}
    assert (not list(validator.iter_errors(data))) is ok
