"""Progress bars: tqdm on a terminal, nothing in a pipe (logs and CI stay clean)."""
from __future__ import annotations

import os
import pty
import subprocess
import sys

import pytest

CODE = ("from equitac_sdk.progress import progress_bar\n"
        "bar = progress_bar(3, 'rendering key', unit='frame')\n"
        "for _ in range(3):\n"
        "    bar.update(1)\n"
        "bar.close()\n"
        "print('kind', type(bar).__module__.split('.')[0])\n")


def test_silent_when_stderr_is_not_a_terminal():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "kind equitac_sdk" and out.stderr == ""


def test_tqdm_bar_on_a_terminal():
    pytest.importorskip("tqdm", reason="tqdm comes with the train / sim / dev extras")
    pid, fd = pty.fork()
    if pid == 0:  # child: stdout and stderr are the pseudo-terminal, 100 columns wide like a real one
        import fcntl
        import struct
        import termios

        fcntl.ioctl(1, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
        os.execv(sys.executable, [sys.executable, "-c", CODE])
    data = b""
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            break
        if not chunk:
            break
        data += chunk
    os.waitpid(pid, 0)
    text = data.decode(errors="replace")
    assert "kind tqdm" in text, text
    assert "rendering key:" in text and "/3 [" in text, text


def test_disabled_bar_is_silent_even_on_a_terminal():
    from equitac_sdk.progress import progress_bar

    bar = progress_bar(5, "x", enabled=False)
    bar.update(5)
    bar.set_postfix_str("loss 0.1")
    bar.close()
    assert bar.disable
