"""The main window: live plots, stuck risk, alarms, terrain, scenarios, history and link; live or replay.

Datagrams enter through ``feed`` (from the downlink socket, a replay, or a test). Alarm events
refresh the alarms panel at once; everything else is redrawn by a timer (``redraw_hz``).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from PySide6 import QtCore, QtGui, QtWidgets

from estimator.errors import ConfigError
from estimator.protocols.endpoints import format_endpoint
from estimator.protocols.telemetry import ALL_ALARMS, LEVEL_THRESHOLDS, TelemetryGate
from estimator.protocols.telemetry.codec import Packet
from gse.link.downlink import Downlink
from gse.link.uplink import Uplink, load_ring
from gse.models.alarms import SLIP
from gse.models.commands import CommandRecord, CommandTracker
from gse.models.events import Event, EventLog
from gse.models.ground import GroundModel
from gse.models.limits import LimitMonitor, LimitSet
from gse.models.onboard_utc import utc_offset_s
from gse.ui.alarms_panel import AlarmsPanel, HistoryPanel
from gse.ui.commands_panel import CommandsPanel, log_csv
from gse.ui.events_panel import EventsPanel
from gse.ui.health_panel import HealthPanel, essentials
from gse.ui.link_panel import LinkPanel
from gse.ui.plots import LivePlots
from gse.ui.risk import RiskPanel
from gse.ui.scenarios_panel import ScenariosPanel
from gse.ui.terrain_view import TerrainView

log = logging.getLogger("rover-gse.window")
REDRAW_HZ = 5.0
"""Plots, risk, terrain and counters are redrawn 5 times a second; an alarm is shown as it arrives."""
REPLAYED_SHELF_S = 1e9
"""A shelving replayed from a session archive lasts until its recorded unshelving or expiry."""
INGEST_PER_TURN = 128
"""Datagrams decoded per turn of the event loop at most (about 15 ms of work): a backlog is drained
over several turns, with the painting, the redraw timer and the operator's input served in between."""


class MainWindow(QtWidgets.QMainWindow):
    """The ground-support tool's window."""

    def __init__(self, *, downlink: Downlink | None = None, uplink: Uplink | None = None,
                 clock: Callable[[], float] = time.monotonic, stale_after_s: float = 2.0,
                 thresholds: dict[int, float] | None = None, redraw_hz: float = REDRAW_HZ,
                 run_args: tuple[str, ...] = (), telemetry_key: Any = None) -> None:
        super().__init__()
        self.setWindowTitle("rover-gse")
        self.clock = clock
        thresholds = thresholds or dict(LEVEL_THRESHOLDS)
        self.ground = GroundModel(lambda: self.clock(), stale_after_s=stale_after_s,
                                  stuck_threshold=thresholds[3], levels=thresholds, key=telemetry_key)
        self.downlink, self.uplink = downlink, uplink
        self.utc: Callable[[], float] = time.time
        """UTC now (epoch s) for the history: the wall clock live, the recording's capture time in replay."""
        self.ground.alarms.utc = lambda: self.utc()
        self.ground.listeners.append(self._command_reply)
        self.events = EventLog()
        """The session's event log (commands, replies, verification, alarms, restarts, the link)."""
        self.tracker = CommandTracker(self.events, lambda: self.utc())
        """Every command with its verification stages, and the command alarms (gse.models.commands)."""
        self.archive: Any = None
        """The live session's archive (gse.link.archive.SessionArchive), set by ``attach_archive``."""
        if downlink is not None and "--telemetry-to" not in run_args:
            host, port = downlink.address[:2]
            # a run's telemetry comes here live
            run_args = ("--telemetry-to", format_endpoint(host, port), *run_args)
        self.alarm_shown: list[tuple[int, int]] = []
        """(rover alarm id, time.monotonic_ns) when each alarm event was painted on the alarms panel."""
        self.redraws = 0
        self.on_close: list[Callable[[], None]] = []
        """Called once when the window closes (rover-gse's live --summary-json)."""
        self._build(thresholds, run_args)
        self.redraw_ms = 1000.0 / redraw_hz
        self.closed = False
        self.signal_timer: QtCore.QTimer | None = None
        """rover-gse's timer that lets Python's signal handlers run (set by gse.cli)."""
        self.ingest_turns = 0
        """Calls of ``poll_downlink`` (each reads one bounded batch)."""
        self.timer = QtCore.QTimer(self)
        self.timer.setSingleShot(True)
        self.timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)    # a coarse timer fires up to 5 % early
        self.timer.timeout.connect(self.redraw)
        self.timer.start(int(self.redraw_ms))
        self.notifier = None
        if downlink is not None:
            self.notifier = QtCore.QSocketNotifier(downlink.fileno(), QtCore.QSocketNotifier.Type.Read, self)
            self.notifier.activated.connect(self.poll_downlink)

    def _build(self, thresholds: dict[int, float], run_args: tuple[str, ...]) -> None:
        self.banner = QtWidgets.QLabel("")
        self.banner.setVisible(False)
        self.banner.setWordWrap(True)
        self.banner.setStyleSheet("background:#c0392b; color:white; font-weight:bold; padding:4px")
        self.plots = LivePlots()
        self.plots.set_thresholds(thresholds)
        self.risk = RiskPanel()
        self.alarms = AlarmsPanel(self.ground.alarms, lambda: self.clock(), on_ack=self.send_acks)
        self.terrain = TerrainView()
        self.history = HistoryPanel(self.ground.alarms)
        self.scenarios = ScenariosPanel(run_args=run_args)
        self.link = LinkPanel(self.send_command, uplink_enabled=bool(self.uplink and self.uplink.enabled))
        self.link.utc = lambda: self.utc()
        self.commands_panel = CommandsPanel(self.tracker, lambda: self.clock(), self.resend,
                                            changed=lambda: self._sync_events())
        self.events_panel = EventsPanel(self.events)
        right = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
        self.health_panel = HealthPanel(self.tracker)
        """Device health on the Live tab; what must never be missed (a silent device, wheels held, scanning
        off, a refused command) is on the status line too, always in view."""
        for w in (self.risk, self.health_panel, self.alarms, self.terrain):
            right.addWidget(w)
        right.setSizes([150, 130, 190, 330])
        live = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        live.addWidget(self.plots)
        live.addWidget(right)
        live.setSizes([760, 640])
        self.tabs = QtWidgets.QTabWidget()
        for widget, name in ((live, "Live"), (self.scenarios, "Scenarios"), (self.history, "Alarm history"),
                             (self.link, "Link and commands"), (self.commands_panel, "Commands"),
                             (self.events_panel, "Event log")):
            self.tabs.addTab(widget, name)
        central = QtWidgets.QWidget()
        layout = QtWidgets.QVBoxLayout(central)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addWidget(self.banner)
        layout.addWidget(self.tabs, 1)
        self.bottom = QtWidgets.QVBoxLayout()
        layout.addLayout(self.bottom)
        self.setCentralWidget(central)
        self.status = QtWidgets.QLabel("")
        self.statusBar().addPermanentWidget(self.status, 1)

    # --- data in ------------------------------------------------------------------------------
    def poll_downlink(self, *_: object) -> None:
        """Decode what waits on the downlink, at most ``INGEST_PER_TURN`` datagrams; the alarms panel is
        redrawn once for all of them. A longer backlog wakes the notifier again on the next loop turn."""
        self.ingest_turns += 1
        if self.downlink is None:
            return
        self.feed_many(self.downlink.receive(INGEST_PER_TURN))
        c, d = self.ground.counters, self.downlink
        c.dropped, c.dropped_bytes, c.refused_source = d.overflowed, d.overflowed_bytes, d.refused_source

    def feed(self, datagram: bytes) -> None:
        """One datagram in; an alarm event shows on the panel before this returns."""
        self.feed_many([datagram])

    def feed_many(self, datagrams: list[bytes]) -> None:
        """Datagrams in; the alarm events among them are painted on the panel before this returns."""
        events = []
        for datagram in datagrams:
            events += [p for p in self.ground.ingest(datagram) if p.name == "alarm_event"]
        self._sync_events()
        if len(self.ground.alarms.history) != self._history_seen:
            self._history_seen = len(self.ground.alarms.history)
            self.alarms.refresh()
            if events:
                self.alarms.table.viewport().repaint()
                shown_ns = time.monotonic_ns()
                self.alarm_shown += [(int(p["alarm_id"]), shown_ns) for p in events]
        if self.ground.counters.total_rejected != self._rejected_seen:
            self._rejected_seen = self.ground.counters.total_rejected
            self.link.refresh(self.ground)

    _history_seen = 0
    _rejected_seen = 0
    _session_seen = 1

    def reset(self) -> None:
        """Forget everything shown (a replay seeks back): new models behind the same panels."""
        g = self.ground
        self.ground = GroundModel(g.now, stale_after_s=g.alarms.stale_after_s,
                                  stuck_threshold=g.stuck_threshold,
                                  levels=dict(g.alarms.thresholds), key=g.gate.key, limits=g.limit_set)
        self.alarms.model = self.history.model = self.ground.alarms
        self.ground.alarms.utc = lambda: self.utc()
        self.ground.listeners.append(self._command_reply)
        self.events.forget()
        self.tracker.reset()
        self._history_seen = self._rejected_seen = 0
        self._session_seen = 1
        self.history.refresh()
        self.terrain.forget()
        self.scenarios.forget_live()
        self.link.forget_replies()

    def show_tab(self, name: str) -> None:
        """Bring a tab forward by its name or the start of it, any case (rover-gse --tab)."""
        names = [self.tabs.tabText(i) for i in range(self.tabs.count())]
        match = [i for i, n in enumerate(names) if n.lower().startswith(name.strip().lower())]
        if not name.strip() or not match:
            raise ConfigError(f"--tab {name!r}: allowed {', '.join(repr(n) for n in names)} (or the start "
                              "of one, any case)")
        self.tabs.setCurrentIndex(match[0])

    def show_damage(self, text: str) -> None:
        """The red banner (a damaged recording, a link problem)."""
        self.banner.setText(text)
        self.banner.setVisible(True)

    # --- commands up --------------------------------------------------------------------------
    def send_acks(self, keys: list[tuple[str, int]], all_: bool) -> None:
        """Send the operator's acknowledgements up (ack_alarm with the rover's alarm id, or all)."""
        if all_:
            self.send_command("ack_alarm", alarm_id=ALL_ALARMS)
            return
        for key in keys:
            if key[0] != SLIP:                            # a ground limit's alarm: the rover has none
                continue
            alarm = self.ground.alarms.current(key)       # the current occurrence, never an older one
            rover_id = alarm.rover_id if alarm is not None else None
            if rover_id is None:
                self.link.note(f"ack of {key[1]} not sent up: the rover gave it no alarm id")
                continue
            self.send_command("ack_alarm", alarm_id=rover_id)

    def send_command(self, name: str, resend_of: int | None = None, **values: int) -> None:
        """Send one command up, or say why it cannot be sent."""
        if self.uplink is None:
            self.link.note(f"{name} not sent: no uplink (replay, or no rover address)")
            return
        try:
            seq, _ = self.uplink.send(name, **values)
        except (ConfigError, OSError) as exc:
            self.link.note(f"{name} not sent: {exc}")
            return
        self.ground.commands.sent.append({"command": name, "cmd_seq": seq, **values})
        self.link.note(f"sent {name} {values or ''} seq {seq}")
        self._sync_events()                       # an acknowledgement's event before its command's
        u = self.uplink
        self.tracker.sent(name, seq, values, self.clock(), self.ground.alarms.last_t_s, u.reply_timeout_s,
                          u.tries, resend_of=resend_of)
        if self.archive is not None:
            self.archive.sent(u.sent_packets[-1])

    def resend(self, record: CommandRecord) -> None:
        """The operator resends a command (Commands tab): a new command with the same values."""
        self.send_command(record.name, resend_of=record.number, **record.values)

    def _command_reply(self, p: Packet) -> None:
        """A command_reply for the uplink's command: answered (no resend, no report of it), and its stages;
        a status packet: the done stage of the commands whose effect it shows."""
        if p.name == "command_reply" and self.uplink is not None:
            self.uplink.answered(p.values)
            self._sync_events()
            self.tracker.reply(self.ground.commands.replies[-1], p.t_s, self.clock())
        elif p.name == "status":
            self._sync_events()
            self.tracker.status(p.values, p.t_s, self.clock())

    def _overdue_commands(self) -> None:
        """Commands unanswered in time are sent again; the log says so, and when one never got a reply."""
        u = self.uplink
        if u is not None:
            tries = {seq: item.tries for seq, item in u.pending.items()}
            for note in u.overdue():
                self.link.note(note)
            if self.archive is not None:                  # each resend (the same bytes again) archived too
                for seq, item in u.pending.items():
                    if item.tries > tries.get(seq, item.tries):
                        self.archive.sent(item.packet)
            given_up = {item.cmd_seq for item in u.unanswered}
            self.tracker.tick(self.clock(), self.ground.alarms.last_t_s,
                              {seq: item.tries for seq, item in u.pending.items()}, given_up)
        else:
            self.tracker.tick(self.clock(), self.ground.alarms.last_t_s, {}, set())
        self._sync_events()

    def _sync_events(self) -> None:
        """The alarm histories' new entries into the event log."""
        self.events.sync(self.ground.alarms.history)
        self.events.sync(self.tracker.alarms.history, self.tracker.label)

    def replay_event(self, data: bytes) -> None:
        """One recorded event of a session archive: into the event log as it was, its command record into
        the Commands tab, and what the operator did to an alarm (acknowledged, shelved) done again."""
        try:
            event = Event.from_json(data)
        except ValueError:
            return
        self._sync_events()
        self.events.append(event)
        if event.kind in ("command", "reply", "verification"):
            self.tracker.apply(event, self.clock())
        what, source, level = event.data.get("event"), event.data.get("source"), event.data.get("level")
        model = self.tracker.alarms if source == self.tracker.alarms.source else self.ground.alarms
        if event.kind == "alarm" and isinstance(source, str) and isinstance(level, int):
            key = (source, level)
            with contextlib.suppress(KeyError, ValueError):
                if what == "acknowledged":
                    model.acknowledge(key, self.clock())
                elif what == "shelved":              # until the recorded unshelving or expiry, below
                    model.shelve(key, REPLAYED_SHELF_S, self.clock())
                elif what in ("unshelved", "shelf expired"):
                    model.unshelve(key, self.clock(), reason=what)
        self._sync_events()

    def replaying_archive(self, archive: bool) -> None:
        """A replay: of a session archive (its recorded events and commands shown, none derived again), or
        of a bench recording (the event log derived from what it plays, as live)."""
        self.events.recorded = archive
        self.tracker.live = False

    def attach_archive(self, archive: Any) -> None:
        """Archive the session from now: every datagram taken from the downlink, every command sent, every
        event of the log."""
        self.archive = archive
        info = {}
        if self.downlink is not None:
            self.downlink.tap = archive.received
            info["listen"] = format_endpoint(*self.downlink.address[:2])
        if self.uplink is not None:
            info["rover"] = format_endpoint(*self.uplink.rover)
        archive.describe(info)
        self.events.listeners.append(archive.event)
        self.events.add("archive", f"session archive in {archive.folder}", self.ground.alarms.last_t_s,
                        self.utc())

    def _attach_run_uplink(self) -> None:
        """A run started from the scenarios panel: command its onboard with the run's own key and port."""
        run_dir = self.scenarios.run_dir
        if run_dir is None or run_dir == self._uplink_run:
            return
        key_file, endpoints = run_dir / "onboard" / "command.key", run_dir / "onboard" / "endpoints.json"
        if not (key_file.exists() and endpoints.exists()):
            return
        try:
            address = json.loads(endpoints.read_text(encoding="utf-8"))["command"]
            uplink = Uplink(load_ring(str(key_file)), address)
        except (OSError, ValueError, KeyError, TypeError, ConfigError) as exc:
            self.link.note(f"the run's command port is not usable: {exc}")
            self._uplink_run = run_dir
            return
        if self.uplink is not None:
            self.uplink.close()
        self.uplink, self._uplink_run = uplink, run_dir
        self.use_telemetry_key(uplink.ring, uplink.rover[0])     # the run's telemetry is tagged with it
        self.link.set_uplink(True, f"the run in {run_dir} (port {address})")

    _uplink_run: Path | None = None

    def use_limits(self, limits: LimitSet) -> None:
        """Judge the ground's limits of this set (gse/models/limits.py) from now on, each with alarms of its
        own on the alarms panel and in the history."""
        g = self.ground
        g.limit_set, g.limits = limits, LimitMonitor(limits, g.alarms)
        self.plots.set_attitude_limits(limits.limits)

    def use_telemetry_key(self, key: Any, rover_host: str) -> None:
        """Check every telemetry packet from now on with ``key`` (a key, a key ring; None: unchecked), and
        take datagrams from ``rover_host`` only while a key is set."""
        g = self.ground
        g.gate = TelemetryGate(key, quiet_s=g.gate.quiet_s)
        if self.downlink is not None:
            self.downlink.allow_from = None if key is None else rover_host

    # --- drawing ------------------------------------------------------------------------------
    def redraw(self) -> None:
        """Advance the operator's clock and redraw every display from the models.

        The next redraw starts the set period after this one started, or three times what its drawing took
        (its painting included, the packets it read between its stages not) when the machine is slower
        than that: drawing never takes more than about a third of the time, so the packets (and an alarm
        among them) are read and shown without falling behind.
        """
        start = time.perf_counter()
        self._polled_s = 0.0
        try:
            self._redraw_displays()
        finally:
            took_ms = 1e3 * (time.perf_counter() - start)
            drawing_ms = took_ms - 1e3 * self._polled_s
            if not self.closed:
                # from this redraw's start to the next one's: the set period, or three times its drawing
                self.timer.start(int(max(0.0, max(self.redraw_ms, 3.0 * drawing_ms) - took_ms)))

    def _redraw_displays(self) -> None:
        """Each display from the models, each under its own guard: one that raises does not stop the rest."""
        guard = self._guard
        with guard("downlink"):
            self._poll_between()            # what waits first: an alarm is never held behind a redraw
        with guard("clock"):
            self.ground.tick()
        with guard("plots"):
            self.plots.refresh(self.ground.store, utc_offset_s(self.ground))
        with guard("downlink"):
            self._poll_between()            # an alarm that came during the plots is shown before the rest
        with guard("plots"):
            self.plots.set_thresholds(self.ground.alarms.thresholds)
        with guard("risk"):
            self.risk.refresh(self.ground)
        with guard("alarms"):
            self.alarms.refresh()
        with guard("terrain"):
            if self.ground.session != self._session_seen:      # a rover restart: the terrain model is new
                self._session_seen = self.ground.session
                self.terrain.forget()
            self.terrain.refresh(self.ground.terrain, self.clock())
        with guard("downlink"):
            self._poll_between()
        with guard("history"):
            self.history.refresh_if_changed()
        with guard("link"):
            self._overdue_commands()
            self.link.refresh(self.ground)
        with guard("scenarios"):
            self.scenarios.show_live(self.ground.scenario)
            self._attach_run_uplink()
        with guard("commands"):
            self._archive_check()
            self.commands_panel.refresh()
            self.events_panel.refresh_if_changed()
        with guard("health"):
            self.health_panel.refresh(self.ground, self.ground.now())
        with guard("status"):
            self._show_status()
        self.redraws += 1
        with guard("paint"):
            self._paint_now()

    def _show_status(self) -> None:
        """The status line: onboard time, packets, drops, display errors and STALE."""
        c = self.ground.counters
        latest = self.ground.store.latest_t_s()
        onboard = f"onboard t={latest:.2f} s" if math.isfinite(latest) else "no telemetry yet"
        if self.ground.sessions:
            onboard = f"session {self.ground.session}, {onboard}"
        errors = sum(c.display_errors.values())
        self.status.setText(f"{onboard} | packets {c.total_received} received, {c.total_rejected} rejected"
                            + (f" (latest: {c.last_error[:90]})" if c.last_error else "")
                            + (f" | {c.dropped} DROPPED (the tool fell behind)" if c.dropped else "")
                            + (f" | {errors} DISPLAY ERRORS" if errors else "")
                            + (f" | {c.refused_source} FROM OTHER HOSTS refused" if c.refused_source else "")
                            + (" | STALE" if self.ground.alarms.stale else "")
                            + essentials(self.ground, self.ground.now()) + self._command_essentials())

    def _archive_check(self) -> None:
        """A stopped archive (a full disk) is said once in the event log; the status line keeps it."""
        a = self.archive
        if a is not None and a.problem and not a.reported:
            a.reported = True
            self.events.add("archive", a.problem, self.ground.alarms.last_t_s, self.utc())

    def _command_essentials(self) -> str:
        """The command alarms and a stopped archive, for the status line."""
        t = self.tracker
        parts = [f"{t.alarms.name_of(a.level)}: " + ", ".join(
            f"#{r.number} {r.name}" for r in (t.open_no_reply() if a.level == 2 else t.open_not_done())[-2:])
            + f" ({a.state_text()})" for a in t.alarms.shown() if a.active or not a.acked]
        if self.archive is not None and self.archive.problem:
            parts.append("ARCHIVE STOPPED")
        return "".join(f" | {p}" for p in parts)

    @contextlib.contextmanager
    def _guard(self, display: str) -> Iterator[None]:
        """Run one display's redraw; an exception is counted (counters.display_errors, by display and type),
        logged once per kind with its traceback, and the status says STALE if stale all the same."""
        try:
            yield
        except Exception as exc:  # any display's fault: the tool must go on drawing
            kind = f"{display}: {type(exc).__name__}"
            counts = self.ground.counters.display_errors
            if kind not in counts:
                log.error("display %s raised %s; counted, drawing goes on", display, type(exc).__name__,
                          exc_info=exc)
            counts[kind] += 1
            if display == "status":
                self.status.setText("DISPLAY ERROR" + (" | STALE" if self.ground.alarms.stale else ""))

    def _paint_now(self) -> None:
        """Paint the plots, then the terrain, now (so a redraw's time counts its painting), with the
        downlink read after each: an alarm waits for one view's painting, not for all of it."""
        app = QtCore.QCoreApplication
        for view in (self.plots.view, self.terrain.view):
            # a scene announces its changes through a queued call: deliver it, then paint what is dirty
            app.sendPostedEvents(view.scene(), QtCore.QEvent.Type.MetaCall)
            app.sendPostedEvents(None, QtCore.QEvent.Type.UpdateRequest)
            self._poll_between()

    def _poll_between(self) -> None:
        """Between the stages of a redraw: decode what came meanwhile (an alarm waits one stage only)."""
        if self.downlink is not None:
            start = time.perf_counter()
            self.poll_downlink()
            self._polled_s += time.perf_counter() - start

    _polled_s = 0.0
    """Seconds the current redraw spent reading the downlink between its stages (not drawing)."""

    def closeEvent(self, event: QtGui.QCloseEvent) -> None:  # noqa: N802 (Qt's name)
        """Stop the timer, a scenario run and close the sockets (after the ``on_close`` callbacks)."""
        self.closed = True
        self.timer.stop()
        callbacks, self.on_close = self.on_close, []
        for callback in callbacks:
            callback()
        if self.archive is not None:
            self._sync_events()
            self.archive.close({"alarms.csv": self.ground.alarms.history.to_csv(),
                                "commands.csv": log_csv(self.tracker.records),
                                "events.csv": self.events.to_csv()})
        self.scenarios.stop()
        if self.notifier is not None:
            self.notifier.setEnabled(False)
        for link in (self.downlink, self.uplink):
            if link is not None:
                link.close()
        super().closeEvent(event)
