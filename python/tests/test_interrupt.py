"""Ctrl-C during deltasph.run: the step finishes, a checkpoint and an "interrupted" summary are
written, KeyboardInterrupt is raised; resume() then gives the uninterrupted run, bit for bit."""

import signal
import subprocess
import sys
import textwrap
import time

import pytest

import deltasph

# ~2 s of run on 2 threads: long enough to be interrupted in its time loop
LONG = dict(resolution=24, t_end=3, threads=2)

SCRIPT = textwrap.dedent(
    """
    import signal
    import sys
    import deltasph
    # as at an interactive terminal (a background job of a non-interactive shell starts with
    # SIGINT ignored, and Python then installs no handler of its own: Ctrl-C does nothing)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    # a batch scheduler's SIGTERM as a KeyboardInterrupt (docs/python.md, "Ctrl-C")
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        deltasph.run("dam_break", out=sys.argv[1], progress=False, **%r)
    except KeyboardInterrupt as e:
        print("KeyboardInterrupt", *getattr(e, "__notes__", []), flush=True)
        sys.exit(130)
    print("not interrupted", flush=True)
    """
    % LONG
)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_checkpoints_and_resume_completes(tmp_path, sig):
    d = tmp_path / "stopped"
    p = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(d)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    # wait until the run is in its time loop (its energy table has rows beyond the first)
    energy = d / "energy.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and p.poll() is None:
        if energy.exists() and energy.read_text().count("\n") >= 4:
            break
        time.sleep(0.02)
    assert p.poll() is None, "the run ended before it could be interrupted: " + p.communicate()[1]
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, (out, err)
    assert "KeyboardInterrupt" in out and "resume()" in out
    r = deltasph.open(d)
    assert r.status == "interrupted"
    assert (d / "checkpoint.bin").exists()
    assert r.summary["t"] < LONG["t_end"]
    assert "deltasph resume" in r.summary["message"]

    # resumed, it is the uninterrupted run to the byte
    r.resume(progress=False)
    assert r.status == "completed" and r.summary["t"] == LONG["t_end"]
    whole = deltasph.run("dam_break", out=tmp_path / "whole", progress=False, **LONG)
    for f in ["energy.csv", "probes.csv", "wall_forces.csv"]:
        assert (d / f).read_bytes() == (whole.path / f).read_bytes(), f
    # a finished run extends with a later t_end
    r.resume(t_end=3.2, progress=False)
    assert r.summary["t"] == 3.2 and r.status == "completed"


def test_a_second_run_after_an_interrupt_is_not_stopped(tmp_path):
    # the stop flag is the process's: an interrupted run must not stop the next one
    def stop_now(t, t_end, step):
        raise KeyboardInterrupt

    try:
        deltasph.run("dam_break", out=tmp_path / "a", progress=stop_now, **LONG)
    except KeyboardInterrupt:
        pass
    else:
        raise AssertionError("the progress callable's KeyboardInterrupt did not stop the run")
    assert deltasph.open(tmp_path / "a").status == "interrupted"
    r = deltasph.run("dam_break", out=tmp_path / "b", progress=False, resolution=8, t_end=1.5, threads=2)
    assert r.status == "completed"
