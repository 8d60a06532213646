"""Stopping wheelflex: SIGINT or SIGTERM while it meshes, reduces or integrates leaves an earlier
output untouched and no temporary file behind; a stopped simulation keeps what it computed in
RESULT.partial, readable and marked incomplete. Each test runs the command as a user would (a
separate process), waits until its progress shows the step, then sends the signal."""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "mbs"))

WHEELFLEX = [sys.executable, "-m", "wheelflex.cli"]
EARLIER = b"the result of an earlier run\n"


def _stop_during(argv: list[str], folder: Path, marker: str, signum: int, timeout: float = 300.0) -> tuple[int, str]:
    """Run ``wheelflex argv`` in ``folder``, send ``signum`` once the regular expression
    ``marker`` matches its stderr; return the exit status and the whole stderr."""
    proc = subprocess.Popen(WHEELFLEX + argv, cwd=folder, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
    err = b""
    deadline = time.monotonic() + timeout
    sent = False
    while True:
        ready, _, _ = select.select([proc.stderr], [], [], 1.0)
        if ready:
            chunk = os.read(proc.stderr.fileno(), 65536)
            if not chunk:
                break
            err += chunk
        if not sent and re.search(marker, err.decode(errors="replace")):
            proc.send_signal(signum)
            sent = True
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {marker!r} within {timeout} s (or no exit after the signal):\n{err.decode()[-2000:]}")
    code = proc.wait(timeout=60)
    assert sent, f"the run ended before {marker!r}:\n{err.decode()[-2000:]}"
    return code, err.decode(errors="replace")


def _left(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_sigint_while_meshing_keeps_the_earlier_mesh(tmp_path):
    (tmp_path / "wheelset.msh").write_bytes(EARLIER)
    code, err = _stop_during(["mesh", "--preset", "standard", "-o", "wheelset.msh", "--progress"], tmp_path,
                             r"meshing surfaces \.\.\.", signal.SIGINT)
    assert code == 128 + signal.SIGINT, err[-3000:]
    assert "wheelflex: interrupted (SIGINT); earlier outputs are untouched" in err
    assert "Traceback" not in err
    assert (tmp_path / "wheelset.msh").read_bytes() == EARLIER
    assert _left(tmp_path) == {"wheelset.msh"}


@pytest.mark.slow
def test_sigterm_while_reducing_keeps_the_earlier_body(tmp_path):
    (tmp_path / "body.h5").write_bytes(EARLIER)
    code, err = _stop_during(["reduce", "--preset", "standard", "--size", "0.15", "--modes", "10", "-o", "body.h5",
                              "--progress"], tmp_path, "free-free modes", signal.SIGTERM)
    assert code == 128 + signal.SIGTERM
    assert "wheelflex: interrupted (SIGTERM)" in err and "Traceback" not in err
    assert (tmp_path / "body.h5").read_bytes() == EARLIER
    assert _left(tmp_path) == {"body.h5"}


@pytest.mark.slow
def test_sigterm_while_simulating_keeps_a_readable_incomplete_run(tmp_path):
    from spinning_bodies import wheelset_file

    (tmp_path / "run.h5").write_bytes(EARLIER)
    (tmp_path / "long.toml").write_text("[run]\nduration = 2.0\nstep = 5e-5\noutput_every = 1\n"
                                        "[vehicle]\nspeed_kmh = 100\naxle_load_kn = 140\n[track]\nmodel = \"rigid\"\n")
    code, err = _stop_during(["simulate", str(wheelset_file()), "long.toml", "-o", "run.h5", "--progress"], tmp_path,
                             r"\| [1-9][0-9]*/40000 \[", signal.SIGTERM)
    assert code == 128 + signal.SIGTERM
    assert "the samples computed so far are in run.h5.partial (marked incomplete)" in err
    assert (tmp_path / "run.h5").read_bytes() == EARLIER
    assert _left(tmp_path) == {"run.h5", "run.h5.partial", "long.toml"}
    with h5py.File(tmp_path / "run.h5.partial", "r") as f:
        assert f.attrs["complete"] == False  # noqa: E712 (numpy bool)
        assert f.attrs["stopped"] == "Interrupted: SIGTERM"
        t = f["time"][()]
        assert t.size >= 1 and t[-1] < 2.0 and f["q"].shape[0] == t.size
