"""exo_testbed.deploy: a Python controller drives `testbed rig-emulator` on
loopback through testbed deploy's own loop, monitor and files. Real time,
bounded: the emulator serves one session and ends by itself (1 s of host
silence, or --duration)."""

import json
import re
import subprocess

import numpy as np
import pytest

import exo_testbed as exo

from conftest import REPO
from test_run import PD


def lenient_loopback(tmp_path):
    """rig-loopback.toml with 20 periods of host watchdog and 80 % of a
    period for a reply: a stall of this shared machine (the emulator's
    physics, the interpreter) is not a lost link here."""
    text = (REPO / "scenarios" / "rig-loopback.toml").read_text()
    text = text.replace("\nreply_timeout = 0.3 ", "\nreply_timeout = 0.8 ")
    text = text.replace("\nwatchdog_periods = 2 ", "\nwatchdog_periods = 20 ")
    assert "\nwatchdog_periods = 20 " in text and "\nreply_timeout = 0.8 " in text
    path = tmp_path / "lenient.toml"
    path.write_text(text)
    return path


@pytest.fixture
def emulator(tmp_path, testbed_bin):
    scenario = lenient_loopback(tmp_path)
    proc = subprocess.Popen(
        [str(testbed_bin), "rig-emulator", "--listen", "127.0.0.1:0", "--scenario", str(scenario),
         "--insecure-no-key", "--duration", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    url = None
    for line in proc.stdout:
        m = re.search(r"listening on (udp://127\.0\.0\.1:\d+)", line)
        if m:
            url = m.group(1)
            break
    assert url, proc.stderr.read()
    yield url, scenario
    try:
        proc.wait(timeout=30)
    finally:
        proc.kill()


def test_a_python_controller_completes_rig_loopback_on_the_emulator(tmp_path, emulator):
    url, scenario = emulator
    out = tmp_path / "deploy"
    r = exo.deploy(str(scenario), PD(), rig=url, out=out, insecure_no_key=True)
    assert r.complete, (r.stop, r.traceback)
    assert r.controller == "pd"
    off = r.rig["link"].get("drives_off")
    assert off is None or off["confirmed"], off
    timing = r.rig["timing"]
    assert timing["ticks"] == r.metrics["samples"]
    j = timing["jitter_us"]
    assert j["max"] >= j["p99"] >= j["median"] >= 0.0, j
    written = sorted(p.rsplit("/", 1)[1] for p in r.written)
    assert written == ["rig-events.csv", "run-pd.csv", "run-pd.rrd", "summary.json"], written
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"][0]["controller"] == "pd" and summary["rig"]["timing"] == timing


def test_deploy_refuses_what_testbed_deploy_refuses(tmp_path):
    with pytest.raises(ValueError, match="no rig key"):
        exo.deploy(None, PD(), rig="udp://127.0.0.1:9", out=tmp_path / "a")
    with pytest.raises(ValueError, match="udp://"):
        exo.deploy(None, PD(), rig="http://127.0.0.1:9", out=tmp_path / "b", insecure_no_key=True)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.parametrize(
    "sig, controller",
    [
        # At once, from the wrapper's handler, raised inside the Python PD.
        ("SIGTERM", PD()),
        # A soft stop: Python's KeyboardInterrupt, seen by the registered
        # controller's signal check between its calls.
        ("SIGINT", "tsc-ladrc"),
    ],
)
def test_the_operators_signals_stop_a_python_deploy(tmp_path, emulator, sig, controller):
    import os
    import signal
    import threading

    url, scenario = emulator
    before = signal.getsignal(signal.SIGTERM)
    # Python's own SIGINT handler, as in a terminal: a process started in
    # the background by a shell without job control (`cmd &` in a script,
    # as a CI runner may start this suite) inherits SIGINT ignored, and
    # Python then leaves it ignored, so that a Ctrl-C never comes.
    int_before = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.5, os.kill, (os.getpid(), getattr(signal, sig)))
    timer.start()
    try:
        r = exo.deploy(str(scenario), controller, rig=url, out=tmp_path / "out", insecure_no_key=True)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, int_before)
    assert not r.complete
    if sig == "SIGTERM":
        assert r.stop_reason == "operator" and "SIGTERM" in r.stop, r.stop
    else:
        # A soft stop began and ended as the operator's: the torque
        # envelope, full since the soft start, ramps down before the end,
        # and the stop over the deck stays within the monitor's limits, as
        # `testbed deploy`'s does.
        scale = r.trace["torque_scale"]
        full = np.flatnonzero(scale == 1.0)
        assert len(full) > 0 and full[-1] < len(scale) - 10, scale[::20]
        assert np.all(np.diff(scale[full[-1]:]) <= 1e-12), scale[full[-1]:]
        assert r.stop_reason == "operator" and "SIGINT" in r.stop, r.stop
    off = r.rig["link"]["drives_off"]
    assert off["confirmed"], off
    assert signal.getsignal(signal.SIGTERM) is before
    assert (tmp_path / "out" / "summary.json").exists()
