"""'host:port' parsing: one function, one range per use (destination 1..65535, bind 0..65535), one message."""

from __future__ import annotations

import pytest

from estimator.errors import ConfigError
from estimator.protocols.endpoints import format_endpoint, parse_endpoint


@pytest.mark.parametrize(("text", "expected"), [
    ("127.0.0.1:10950", ("127.0.0.1", 10950)), ("localhost:1", ("localhost", 1)),
    ("::1:65535", ("::1", 65535)), ("host:0001", ("host", 1)),
])
def test_a_destination_is_a_host_and_a_port_1_to_65535(text, expected):
    assert parse_endpoint(text) == expected
    assert parse_endpoint(format_endpoint(*expected)) == expected


@pytest.mark.parametrize("text", ["localhost", ":10950", "host:", "host:0", "host:65536", "host:-1",
                                  "host:1e3", "host:１２", "host: 80", 10950, None])
def test_anything_else_is_refused_saying_what_is_allowed(text):
    with pytest.raises(ConfigError, match=r"^--listen .*: allowed 'host:port' with a port in 1\.\.65535$"):
        parse_endpoint(text, "--listen")


def test_a_socket_to_bind_may_ask_for_any_free_port():
    assert parse_endpoint("127.0.0.1:0", bind=True) == ("127.0.0.1", 0)
    with pytest.raises(ConfigError, match=r"a port in 0\.\.65535 \(0: any free port\)"):
        parse_endpoint("127.0.0.1:65536", bind=True)

