"""Two rover-gse on one machine, as an operator starts them: the second on the same port is refused,
naming the address and what to do; Ctrl-C (SIGINT) or SIGTERM closes a tool and frees its port."""

import select
import signal
import subprocess

from tests.processes import child, script

ENV = {"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}


def live_tool(listen):
    return child([script("rover-gse"), "--listen", listen], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                 text=True, env=ENV)


def address_of(proc):
    ready, _, _ = select.select([proc.stdout], [], [], 30)
    line = proc.stdout.readline() if ready else "(nothing printed in 30 s)"
    assert line.startswith("rover-gse: telemetry on 127.0.0.1:"), line
    assert "commands to 127.0.0.1:10951 (off: no command key)" in line
    return line.split()[3].rstrip(",")


def test_a_second_tool_on_the_port_is_refused_and_a_signal_closes_the_first(tmp_path):
    with live_tool("127.0.0.1:0") as first:
        address = address_of(first)
        second = subprocess.run([script("rover-gse"), "--listen", address], capture_output=True, text=True,
                                timeout=60, env=ENV)
        assert second.returncode == 2, second.stderr
        assert f"downlink {address}: cannot bind (Address already in use)" in second.stderr
        assert "a second rover-gse?" in second.stderr and "send_to" in second.stderr
        first.send_signal(signal.SIGINT)                      # Ctrl-C in the operator's terminal
        assert first.wait(timeout=10) == 0
    with live_tool(address) as third:                         # the port is free again
        assert address_of(third) == address
        third.send_signal(signal.SIGTERM)
        assert third.wait(timeout=10) == 0
