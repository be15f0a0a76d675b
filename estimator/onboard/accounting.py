"""Every line of the LRF stream accounted for: emitted = used + rejected (by reason) + lost on the wire.

The onboard sees only the wire. The sensor stamps each scan with its ms counter, one scan per pan
rotation (``LRF_ROTATION_S``, 50 ms at 1200 rpm), so the stream's scans sit in slots of that period.
``LineAccount`` places every line the driver passes on in its slot (counted from the stream's first
line, or its first after a restart on purpose):

- a slot skipped between two lines is a scan the sensor sent; it is filled first by the stream's replies
  that arrived unusable (the driver's ``wire_rejects``: checksum, truncated, unstable 0M, bad status,
  undecodable, counted as rejected by that reason), the rest are **lost** on the wire;
- a line in a slot already received is a **duplicate** (rejected);
- a line in a slot counted lost (it came late, out of order) is no longer lost, and is used as any line;
- the lost slots of a gap across a reopening of the port (a connection reset, a pty gone and back, the
  driver's restart after silence) are counted apart too (``lost_across_reopen``): the stream ended with
  the connection, so some of them may never have been streamed; the wire cannot tell which.

A stream stopped on purpose (the ground's ``set_scanning``) sends nothing meanwhile: the gap before its
next line is no loss (``restart``). An unusable reply that fills no slot (after the stream's last line)
is still a scan the sensor sent: emitted counts it. So, exactly::

    emitted = received + sum(wire rejects) + lost
    received = used + sum(rejected after arrival)   (every received line ends in one bucket)

``line_accounting`` builds the summary's object; the app fills the buckets after arrival
(estimator/onboard/app.py). The reasons a scan sent is not used:

- on the wire (the driver's): ``checksum``, ``truncated``, ``unstable`` (0M), ``bad_status`` (another
  status, or a scan of another request), ``undecodable`` (a block that is no reply of the stream);
- after arrival: ``duplicate``; ``device_rebooted`` and ``clock_jump`` (the device's data from its clock
  fault on, estimator/onboard/clocks.py); ``scanning_off`` (the ground switched it off);
  ``outside_sweeps`` (between the plan's sweeps); ``repeated_scan``, ``no_echo`` and
  ``attitude_flagged`` (estimator/onboard/data_checks.py); in the pipeline ``before_first_attitude``,
  ``no_attitude_or_tilt`` (never covered by them) and ``pipeline_overflow``; ``run_ended`` (still waiting
  for its phase when the run stopped) and ``after_stop`` (sent before the stream's QT, read after it).
  ``unaccounted`` would be a line lost inside the onboard: never expected, a test checks it is absent.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

from estimator.protocols.samples import LRF_ROTATION_S

MAX_SLOTS_KEPT = 400
"""Slots remembered (received and lost, each): 20 s of the stream; an older late line is no duplicate."""
DUPLICATE = "duplicate"
"""Reject reason of a line whose slot (its timestamp) was received already."""


class LineAccount:
    """The stream's slots: lines received, replies rejected on the wire, slots lost; duplicates found."""

    def __init__(self, period_s: float = LRF_ROTATION_S) -> None:
        self.period_s = float(period_s)
        self.last_t_s: float | None = None
        """The latest device time received."""
        self.lost = 0
        self.lost_across_reopen = 0
        """Of ``lost``: the slots of gaps across a reopening of the port (its stream ended with the connection
        and was started again: slots unread in the dropped connection and slots not streamed at all, which
        the wire cannot tell apart)."""
        self.received = 0
        self.out_of_order = 0
        """Lines earlier than the latest (late ones, and duplicates)."""
        self.late = 0
        """Out-of-order lines that filled a slot counted lost."""
        self.wire_rejected: dict[str, int] = {}
        """The stream's replies that arrived unusable, by reason (the driver's counts)."""
        self.filled = 0
        """Skipped slots filled by unusable replies (the rest of those replies came before the first line or
        after the latest: scans sent outside the span of the lines received)."""
        self._seen_wire: dict[str, int] = {}
        self._credit = 0
        self._anchor: float | None = None
        self._restarted = False
        self._received_slots: deque[int] = deque(maxlen=MAX_SLOTS_KEPT)
        self._lost_slots: deque[int] = deque(maxlen=MAX_SLOTS_KEPT)

    def restart(self) -> None:
        """The stream was stopped on purpose and starts again: the gap before its next line is no loss."""
        self._restarted = True

    def wire(self, counts: Mapping[str, int]) -> None:
        """The driver's cumulative counts of unusable replies: what grew is rejected, and fills gaps."""
        for reason, total in counts.items():
            new = int(total) - self._seen_wire.get(reason, 0)
            if new > 0:
                self.wire_rejected[reason] = self.wire_rejected.get(reason, 0) + new
                self._credit += new
            self._seen_wire[reason] = int(total)

    def _slot(self, t_s: float) -> int:
        assert self._anchor is not None
        return round((t_s - self._anchor) / self.period_s)

    def add(self, t_s: float, reopened: bool = False) -> str | None:
        """One line arrived (``reopened``: the port was reopened since the line before); None when it is to be
        used, else why not (``duplicate``)."""
        self.received += 1
        if self._anchor is None or self._restarted:
            self._anchor, self.last_t_s, self._restarted, self._credit = t_s, t_s, False, 0
            self._received_slots.clear()
            self._lost_slots.clear()
            self._received_slots.append(0)
            return None
        slot = self._slot(t_s)
        if slot in self._received_slots:
            self.out_of_order += int(self.last_t_s is not None and t_s <= self.last_t_s)
            return DUPLICATE
        assert self.last_t_s is not None
        latest = self._slot(self.last_t_s)
        if slot < latest:
            self.out_of_order += 1
            if slot in self._lost_slots:
                self._lost_slots.remove(slot)
                self.lost -= 1
                self.late += 1
        else:
            lost = self.lost
            self._gap(latest, slot)
            self.lost_across_reopen += (self.lost - lost) if reopened else 0
            self.last_t_s = t_s
        self._received_slots.append(slot)
        return None

    def _gap(self, latest: int, slot: int) -> None:
        """Slots skipped between the latest line and this one: the wire's rejects first, the rest lost."""
        skipped = slot - latest - 1
        if skipped <= 0:
            return
        filled = min(skipped, self._credit)
        self._credit -= filled
        self.filled += filled
        self.lost += skipped - filled
        self._lost_slots.extend(range(latest + 1 + filled, slot))

    @property
    def emitted(self) -> int:
        """Scans the sensor sent while the stream ran, as the wire shows them."""
        return self.received + sum(self.wire_rejected.values()) + self.lost


def line_accounting(account: LineAccount, received: int, used: int,
                    rejected: Mapping[str, int]) -> dict[str, Any]:
    """The summary's ``line_accounting``: emitted, used, rejected by reason, lost (and the lines received).

    ``received`` counts every line the driver passed on (those cut at a clock fault too, which never
    reach the account); ``rejected`` the reasons after arrival. Reasons with no line are left out.
    """
    cut_before_account = received - account.received
    reasons = {**account.wire_rejected}
    for reason, n in rejected.items():
        reasons[reason] = reasons.get(reason, 0) + n
    return {"emitted": account.emitted + cut_before_account, "used": used, "lost": account.lost,
            "lost_across_reopen": account.lost_across_reopen, "received": received,
            "rejected": {k: v for k, v in sorted(reasons.items()) if v}}
