"""The links' UDP addresses as 'host:port' text: one parser, one port range, one error message.

Every 'host:port' of the project goes through ``parse_endpoint``: the onboard's telemetry
destinations (``[telemetry] send_to``) and its endpoints file, ``rover-bench run --telemetry-to``,
and the ground tool's ``--listen`` and ``--rover``. A destination's port is 1..65535; a socket to be
bound (``bind=True``) may ask for port 0, which the system replaces by any free port.
"""

from __future__ import annotations

from estimator.errors import ConfigError

PORT_MAX = 65535
"""Largest UDP/TCP port number."""
ENDPOINT_PATTERN = r"^.+:[0-9]+$"
"""JSON Schema pattern of a 'host:port' string (the port's range is checked by ``parse_endpoint``)."""


def endpoint_rule(bind: bool = False) -> str:
    """What an endpoint may be, in words (the tail of every refusal)."""
    ports = f"0..{PORT_MAX} (0: any free port)" if bind else f"1..{PORT_MAX}"
    return f"'host:port' with a port in {ports}"


def parse_endpoint(text: object, what: str = "", *, bind: bool = False) -> tuple[str, int]:
    """('host', port) from 'host:port'; ConfigError naming ``what`` (an option or key), the text and
    what is allowed."""
    host, sep, port = text.rpartition(":") if isinstance(text, str) else ("", "", "")
    lowest = 0 if bind else 1
    if not (sep and host and port.isascii() and port.isdigit() and lowest <= int(port) <= PORT_MAX):
        head = f"{what} " if what else ""
        raise ConfigError(f"{head}{text!r}: allowed {endpoint_rule(bind)}")
    return host, int(port)


def format_endpoint(host: str, port: int) -> str:
    """'host:port' text of an address (what ``parse_endpoint`` reads back)."""
    return f"{host}:{port}"
