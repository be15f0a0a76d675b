"""The ``rover-bench`` command: list, check, run and reproduce scenarios, and run campaigns.

Exit codes of ``run``: 0 every criterion passed, 1 a criterion failed, 2 bad input (nothing ran),
3 the runner raised or the disk filled (result.json is still written, with passed=false and the error;
a full disk named with the path and the space left), 128 + the signal's number when SIGTERM (143) or
SIGINT (130) stopped the run (result.json's error begins ``signal: SIGTERM``). Several scenarios
or ``--suite FILE`` run as a suite (scenarios.suite.command): 0 every run passed, 1 a run failed, 2 bad
input (nothing ran), 3 a run could not run (3 wins over 1).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

from estimator.errors import ConfigError, DiskFullError, RoverError, is_disk_full
from estimator.protocols.endpoints import parse_endpoint
from scenarios.cli.outputs import check_output_dir, check_output_file
from scenarios.format.criteria import evaluate_all
from scenarios.format.loader import load_scenario
from scenarios.format.metrics import undeclared
from scenarios.format.schema import MODES, Scenario
from scenarios.judging.results import RESULT_FILE, RunResult, dumps, write_junit
from scenarios.registry import Runner, get_reproduction, get_runner, list_scenarios

EXIT_PASS, EXIT_FAIL, EXIT_INPUT, EXIT_ERROR = 0, 1, 2, 3
"""Exit codes: all criteria passed, a criterion failed, bad input, the runner raised (or the disk is full);
a run stopped by a signal exits 128 + its number (scenarios.runners.stopping)."""
DISK_FULL = "disk full: cannot write"
"""How every full-disk error begins (estimator.errors.DiskFullError), the onboard's too."""


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port (0 to 65535)")
    return value


def _endpoint(text: str) -> tuple[str, int]:
    try:
        return parse_endpoint(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with its subcommands."""
    parser = argparse.ArgumentParser(prog="rover-bench", description="Rover HIL test bench scenarios.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("list", help="list the library scenarios with their descriptions")
    check = sub.add_parser("check", help="validate scenario files without running them")
    check.add_argument("scenarios", nargs="+", metavar="NAME_OR_FILE")
    run = sub.add_parser("run", help="run scenarios (one, several or a suite) and judge their criteria")
    run.add_argument("scenarios", nargs="*", metavar="NAME_OR_FILE",
                     help="library name or path to a .toml file; several run as a suite in DIR/<name>/")
    run.add_argument("--suite", metavar="NAME_OR_FILE",
                     help="a suite file (TOML), or the name of one in scenarios/suites (ci, faults)")
    run.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="set a scenario key (dotted, e.g. rover.speed_m_s=0.03; the value as TOML); "
                          "repeatable; a suite: every run")
    run.add_argument("--jobs", type=_positive_int, metavar="N",
                     help="a suite: runs at once in child processes (default: the cores, at most the runs)")
    run.add_argument("--timeout", type=_positive_float, metavar="S",
                     help="a suite: stop a run after S wall seconds (an error, exit 3)")
    run.add_argument("--seed", type=int,
                     help="override scenario.seed (derived seeds follow; a suite: every run)")
    run.add_argument("--junit", type=Path, metavar="FILE",
                     help="also write JUnit XML here (a suite always writes DIR/junit.xml)")
    run.add_argument("--mode", choices=MODES, help="override scenario.mode")
    run.add_argument("--speed", type=_positive_float, default=1.0, metavar="X",
                     help="HIL pace: simulated seconds per wall second (default 1.0)")
    run.add_argument("--attitude", choices=("can", "serial"), default="can",
                     help="HIL: the onboard reads the AMU as CAN frames (default) or its serial text output")
    run.add_argument("--telemetry-to", type=_endpoint, action="append", default=[], metavar="HOST:PORT",
                     help="also send the telemetry here, e.g. a rover-gse (HIL: onboard and bench-only "
                          "packets; direct mode: the onboard's; either way the run's recording keeps them)")
    run.add_argument("--command-port", type=int, default=0, metavar="PORT",
                     help="UDP port on 127.0.0.1 relaying commands to the onboard, recorded (default: any; "
                          "OUT/endpoints.json says which)")
    run.add_argument("--key-file", type=Path, metavar="FILE",
                     help="HIL: the onboard's command key (hex) instead of a fresh one per run")
    devices = sub.add_parser("devices", help="serve a scenario's world and devices on ports until stopped")
    devices.add_argument("--scenario", default="flat_standing", metavar="NAME_OR_FILE",
                         help="library name or path to a .toml file (default flat_standing)")
    devices.add_argument("--speed", type=_positive_float, default=1.0, metavar="X",
                         help="pace: simulated seconds per wall second (default 1.0)")
    devices.add_argument("--lrf-port", type=_port, default=0, metavar="N",
                         help="TCP port of the LRF's SCIP server (default 0: any free one)")
    devices.add_argument("--pty-dir", type=Path, metavar="DIR",
                         help="link the ptys as DIR/lrf, DIR/can, DIR/amu (stable names across restarts)")
    devices.add_argument("--fault", type=Path, metavar="FILE",
                         help="schedule the faults of a TOML file ([[faults]] tables as in a scenario); "
                              "a bad file is refused before any port opens (exit 2)")
    devices.add_argument("--fault-origin", choices=("first-command", "power-on"), default="first-command",
                         help="when the file's start_s count from: the onboard's first command (its first "
                              "tilt command on the CAN bus, as in a HIL run; default) or power-on")
    devices.add_argument("--control-port", type=_port, default=0, metavar="N",
                         help="TCP port on 127.0.0.1 of the control interface (default 0: any free one; the "
                              "endpoints line names it as control): one command a line, 'fault {table}' "
                              "injects a fault starting start_s from now, 'faults' reports, 'time'")
    reproduce = sub.add_parser("reproduce", help="reproduce a result of the paper")
    reproduce.add_argument("name", metavar="NAME")
    reproduce.add_argument("--json", type=Path, metavar="FILE", help="write the result here")
    reproduce.add_argument("--out", type=Path, metavar="DIR", help="output folder")
    reproduce.add_argument("--seeds", type=_positive_int, metavar="N", help="number of seeds")
    reproduce.add_argument("--source", choices=("bench", "synthetic"), default="bench",
                           help="section 5: the PyBullet bench (default) or the analytic terrain")
    from scenarios.cli.campaign import add_parser as add_campaign

    add_campaign(sub, _positive_int)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rover-bench`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if args.command == "run" and not any(e.startswith("-") for e in extra):
            args.scenarios += extra  # run A --set k=v B: names after options are scenarios too
        elif extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code) if isinstance(exc.code, int) else EXIT_INPUT
    commands = {"list": cmd_list, "check": cmd_check, "run": cmd_run, "reproduce": cmd_reproduce,
                "devices": cmd_devices, "campaign": cmd_campaign}
    return commands[args.command](args)


def _error(message: str) -> None:
    print(f"rover-bench: error: {message}", file=sys.stderr)


def cmd_list(args: argparse.Namespace) -> int:
    """Print the library scenarios, one a line."""
    scenarios = list_scenarios()
    width = max((len(name) for name in scenarios), default=0)
    for name, description in scenarios.items():
        print(f"{name:<{width}}  {description}")
    return EXIT_PASS


def cmd_check(args: argparse.Namespace) -> int:
    """Validate scenario files; 0 when all are valid, 2 otherwise."""
    code = EXIT_PASS
    for name in args.scenarios:
        try:
            scenario = load_scenario(name)
        except ConfigError as exc:
            _error(str(exc))
            code = EXIT_INPUT
        else:
            print(f"ok  {scenario.name}  ({scenario.source}, {len(scenario.criteria)} criteria)")
    return code


def cmd_run(args: argparse.Namespace) -> int:
    """Load, run, judge, write result.json (and JUnit), print the verdict; several runs: a suite."""
    if args.suite is not None or len(args.scenarios) != 1:
        try:
            check_output_dir("--out", args.out)
            check_output_file("--junit", args.junit)
        except ConfigError as exc:
            _error(str(exc))
            return EXIT_INPUT
        from scenarios.suite.command import run_suite

        return run_suite(args)
    from scenarios.runners import stopping

    with stopping.handle_signals():  # SIGTERM, SIGINT: the run ends through its cleanup, result.json says so
        return _cmd_run_one(args)


def _cmd_run_one(args: argparse.Namespace) -> int:
    """One scenario: checked, then run in this process."""
    from scenarios.suite.overrides import load, parse_sets

    try:
        check_output_dir("--out", args.out)
        check_output_file("--junit", args.junit)
        if args.jobs is not None or args.timeout is not None:
            raise ConfigError("--jobs and --timeout apply to a suite (several scenarios or --suite); "
                              "one scenario runs in this process")
        sets = parse_sets(args.set)
        scenario = load(args.scenarios[0], sets, seed=args.seed, mode=args.mode)
        runner = get_runner(scenario.mode)
        options = runner_options(runner, scenario, args)
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_INPUT
    except ImportError as exc:
        runner, options = _broken_runner(f"runner for mode {scenario.mode!r} cannot be imported: {exc}"), {}
    return _run_one(args, scenario, runner, options, sets)


def _run_one(args: argparse.Namespace, scenario: Scenario, runner: Runner, options: dict[str, Any],
             sets: Mapping[str, Any]) -> int:
    """One run: its recording, the runner, the verdict; result.json's room taken before anything big."""
    from scenarios.cli.result_file import reserve, result_signal, say_result_final, write_final
    from scenarios.runners import stopping
    from scenarios.runners.link import RunLink
    from scenarios.suite.provenance import Start, provenance

    result_fd = result_signal()  # a suite's child: said once result.json is final, before the report
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        link = RunLink(args.out, scenario.name, args.telemetry_to, args.command_port, args.key_file)
    except (RoverError, ValueError, OSError) as exc:
        if is_disk_full(exc):  # no room for the recording: an environment fault
            _error(_disk_full_text(exc, args.out))
            return EXIT_ERROR
        if not isinstance(exc, RoverError | ValueError):
            raise
        _error(str(exc))
        return EXIT_INPUT
    if runner.telemetry_to:
        options["telemetry_to"] = link.onboard_send_to  # the in-process onboard's downlink is recorded too
    start = Start()
    try:
        reserve(args.out, scenario)
        result = execute(scenario, runner, args.out, speed=args.speed, link=link, options=options)
        link.verdict(link.last_t_s, result.passed, [(c.passed, _number(c.value), c.text)
                                                    for c in result.criteria])
    except DiskFullError as exc:  # no room for result.json even at the start: nothing ran
        _error(str(exc))
        return EXIT_ERROR
    finally:
        link.close()
    result = _with_recording_failure(result, link.recorder.failure)
    record = provenance(scenario, start, overrides=sets, metrics=result.metrics, sim_s=link.last_t_s)
    record["telemetry_link"] = link.telemetry_summary()     # what the recorder refused, by reason
    try:
        paths = {"result": write_final(result, args.out, record), "recording": link.recorder.path}
        if args.junit is not None:
            paths["junit"] = write_junit(result, args.junit)
    except OSError as exc:
        _error(_disk_full_text(exc, args.out) if is_disk_full(exc) else f"cannot write the result: {exc}")
        return EXIT_ERROR
    print_verdict(result, paths)
    sys.stdout.flush()
    say_result_final(result_fd)
    if stopping.received() is None and DISK_FULL not in (result.error or ""):  # no page on a full disk
        _report(args.out)  # after the run has ended (off its timing): the page of its folder
    stopped = stopping.received()
    if result.error is not None:
        return stopped.exit_code if stopped is not None else EXIT_ERROR
    return EXIT_PASS if result.passed else EXIT_FAIL


def _report(out: Path) -> None:
    """OUT/report.html (scenarios.report), its path printed; a report that fails is a warning, the verdict
    stands."""
    from scenarios.report.run_report import write_report_safely

    path = write_report_safely(out)
    if path is not None:
        print(f"  report: {path}", flush=True)


def _disk_full_text(exc: BaseException, path: Path) -> str:
    """The message of a full disk: the path and the space left."""
    if isinstance(exc, DiskFullError) or not isinstance(exc, OSError):
        return str(exc)
    return str(DiskFullError.of(exc, path))


def _with_recording_failure(result: RunResult, failure: Exception | None) -> RunResult:
    """The result, an error when the recording stopped on a full disk (the run itself went on)."""
    if failure is None or result.error is not None:
        return result
    _error(str(failure))
    return dataclasses.replace(result, passed=False, error=str(failure))


def _broken_runner(message: str) -> Runner:
    def run(scenario: Scenario, out_dir: Path, *, speed: float = 1.0, **_options: Any) -> dict:
        raise ConfigError(message)
    return Runner(run)


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def runner_options(runner: Runner, scenario: Scenario, args: argparse.Namespace) -> dict[str, Any]:
    """The runner's keyword options from the command line (ConfigError for one it does not declare)."""
    attitude = getattr(args, "attitude", "can")
    if attitude == "can":
        return {}
    if scenario.mode != "hil":
        raise ConfigError(f"--attitude {attitude}: applies to HIL runs only (mode is {scenario.mode!r})")
    if not runner.attitude:
        raise ConfigError(f"--attitude {attitude}: the {scenario.mode!r} runner takes no attitude option")
    return {"attitude": attitude}


def execute(scenario: Scenario, runner: Runner, out_dir: Path, *, speed: float = 1.0,
            link: Any = None, options: Mapping[str, Any] | None = None) -> RunResult:
    """Call the runner, evaluate the criteria; a runner error gives a failed result carrying its text.

    A project error (a RoverError: the onboard stopped, a device failed) is reported by its message;
    any other exception also prints its traceback (a bug).
    """
    from scenarios.runners import stopping

    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    metrics: Mapping[str, Any] = {}
    outputs: Mapping[str, Any] = {}
    faults: Any = ()
    error = None
    try:
        stopping.check()  # a signal while the scenario loaded: the runner does not start
        extra = {"link": link} if link is not None and runner.link else {}
        returned = runner(scenario, out_dir, speed=speed, **extra, **(options or {}))
        metrics, outputs = _unpack(returned)
        faults = returned.get("faults") or ()  # the bench's fault log (HIL runs with [[faults]])
    except stopping.RunStopped as exc:  # the runner's cleanup ran: the onboard stopped, the rig closed
        error = str(exc)
        _error(error)
    except Exception as exc:  # the runner's failure is the verdict, not a crash of the command
        if is_disk_full(exc) and not isinstance(exc, DiskFullError):
            exc = DiskFullError.of(exc, out_dir)  # an OSError (is_disk_full)
        error = str(exc) if isinstance(exc, DiskFullError) else f"{type(exc).__name__}: {exc}"
        if not isinstance(exc, RoverError):
            traceback.print_exc(file=sys.stderr)
        else:
            _error(error[:2000])
    criteria = evaluate_all(scenario.criteria, metrics)
    return RunResult.judge(scenario.name, scenario.seed, scenario.mode, criteria, metrics=metrics,
                           outputs=outputs, duration_wall_s=time.monotonic() - started, error=error,
                           seeds=scenario.seeds(), faults=faults)


def _unpack(returned: Any) -> tuple[Mapping[str, Any], Mapping[str, Any]]:
    """The metrics and outputs of a runner's return value, checked."""
    if not isinstance(returned, Mapping) or not isinstance(returned.get("metrics"), Mapping):
        raise TypeError("runner must return {'metrics': {...}, 'outputs': {...}}, "
                        f"got {returned!r:.200}")
    outputs = returned.get("outputs", {})
    if not isinstance(outputs, Mapping):
        raise TypeError(f"runner 'outputs' must be a mapping, got {outputs!r:.200}")
    unknown = undeclared(returned["metrics"])
    if unknown:
        raise TypeError(f"runner produced metrics not declared in scenarios.format.metrics: {unknown}")
    return returned["metrics"], outputs


def print_verdict(result: RunResult, paths: Mapping[str, Path], stream: TextIO | None = None) -> None:
    """Readable verdict: each criterion PASS/FAIL with its text and measured value; where outputs went."""
    out = stream or sys.stdout
    verdict = "PASS" if result.passed else ("ERROR" if result.error else "FAIL")
    print(f"{verdict}  {result.scenario}  (mode {result.mode}, seed {result.seed}, "
          f"{result.duration_wall_s:.1f} s wall)", file=out)
    if result.error:
        print(f"  ERROR  {result.error}", file=out)
    for criterion in result.criteria:
        mark = "PASS" if criterion.passed else "FAIL"
        print(f"  {mark}  {criterion.message}", file=out)
    passed = sum(c.passed for c in result.criteria)
    print(f"  {passed}/{len(result.criteria)} criteria passed", file=out)
    print("outputs:", file=out)
    for name, path in paths.items():
        print(f"  {name}: {path}", file=out)
    for name, value in result.outputs.items():
        print(f"  {name}: {value}", file=out)


def cmd_devices(args: argparse.Namespace) -> int:
    """Serve the world and devices of a scenario (scenarios.cli.devices); 2 on bad input."""
    from scenarios.cli.devices import cmd_devices as serve_devices

    try:
        return serve_devices(args)
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_INPUT


def cmd_campaign(args: argparse.Namespace) -> int:
    """Run a campaign file on Dask (scenarios.cli.campaign)."""
    from scenarios.cli.campaign import cmd_campaign as run

    return run(args)


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run a reproduction, print what it returns and write it as JSON."""
    try:
        check_output_file("--json", args.json)
        check_output_dir("--out", args.out)
        reproduction = get_reproduction(args.name)
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_INPUT
    except ImportError as exc:
        _error(f"reproduction {args.name!r} cannot be imported: {exc}")
        return EXIT_ERROR
    try:
        returned = reproduction(args)
    except ConfigError as exc:
        _error(str(exc))
        return EXIT_INPUT
    except Exception as exc:  # report, do not crash with a bare traceback only
        traceback.print_exc(file=sys.stderr)
        _error(f"reproduction {args.name!r} failed: {type(exc).__name__}: {exc}")
        return EXIT_ERROR
    text = dumps(returned)
    print(text)
    target = args.json or (args.out / f"{args.name}.json" if args.out is not None else None)
    if target is not None:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text + "\n", encoding="utf-8")
        print(f"written: {target}")
    passed = returned.get("passed") if isinstance(returned, Mapping) else None
    return EXIT_FAIL if passed is False else EXIT_PASS


__all__ = ["EXIT_ERROR", "EXIT_FAIL", "EXIT_INPUT", "EXIT_PASS", "RESULT_FILE", "build_parser", "main"]


if __name__ == "__main__":  # python -m scenarios.cli.main: a suite's child runs
    sys.exit(main())
