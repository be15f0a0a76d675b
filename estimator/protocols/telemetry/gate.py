"""A receiver's door for telemetry: the document's layout and bounds, the tag (with a key), old packets.

``TelemetryGate.check`` decodes one packet as ``decode_packet`` does and, when the gate has the
shared command key (or a key ring: a tag of any of its keys is valid), refuses a packet without a
valid telemetry tag (no_tag, bad_tag) and an authenticated packet more than REPLAY_WINDOW_S of device
time behind the newest one of its origin (replayed). A step back after the link has been quiet for
``quiet_s`` of the receiver's clock is a restarted sender: its time base is taken (``restarts``).
Pure: the receiver gives its own clock.
"""

from __future__ import annotations

from typing import Any

from estimator.errors import PacketError
from estimator.protocols.telemetry.codec import Packet, decode_packet
from estimator.protocols.telemetry.definitions import REPLAY_WINDOW_S


def key_secrets(key: Any) -> tuple[bytes, ...]:
    """The secrets a receiver checks tags with: of a key (bytes), a key ring (``keys``) or none."""
    if key is None:
        return ()
    if isinstance(key, bytes):
        return (key,)
    return tuple(k.secret for k in key.keys)


def signing_secret(key: Any) -> bytes | None:
    """The secret a sender tags with: the key itself, a ring's signing key (the highest id), or None."""
    if key is None or isinstance(key, bytes):
        return key
    return bytes(key.signing.secret)


class TelemetryGate:
    """Checks each telemetry packet; counts what it refused by reason."""

    def __init__(self, key: Any = None, quiet_s: float = 2.0, window_s: float = REPLAY_WINDOW_S) -> None:
        self.key = key
        """What the gate was given (a key, a key ring or None); ``secrets`` are checked."""
        self.secrets = key_secrets(key)
        self.quiet_s, self.window_s = quiet_s, window_s
        self.rejected: dict[str, int] = {}
        self.restarts = 0
        self._newest: dict[bool, tuple[float, float]] = {}   # bench_only -> (device time, receiver time)

    @property
    def authenticated(self) -> bool:
        """True when packets must carry a valid tag (a key is set)."""
        return bool(self.secrets)

    def check(self, data: bytes, now_s: float = 0.0) -> Packet:
        """The packet if it may be shown; PacketError (the codec's reasons, no_tag, bad_tag, replayed)."""
        try:
            packet = decode_packet(data, self.secrets or None)
            if self.secrets:
                self._fresh(packet, bytes(data), now_s)
        except PacketError as exc:
            self.rejected[exc.reason] = self.rejected.get(exc.reason, 0) + 1
            raise
        return packet

    def _fresh(self, p: Packet, raw: bytes, now_s: float) -> None:
        origin = p.bench_only
        newest = self._newest.get(origin)
        if newest is not None and p.t_s < newest[0] - self.window_s:
            if now_s - newest[1] < self.quiet_s:
                behind = newest[0] - p.t_s
                raise PacketError(f"{p.name}: device time {p.t_s:.3f} s is {behind:.1f} s behind the newest "
                                  f"({newest[0]:.3f} s): a replayed or old packet", raw, "replayed")
            self.restarts += 1
            newest = None
        self._newest[origin] = (p.t_s if newest is None else max(p.t_s, newest[0]), now_s)
