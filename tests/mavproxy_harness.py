"""mavproxy.py headless as a subprocess on a pipe: commands in, output lines read on a thread.

Shared by the MAVProxy tests (tests/test_mavproxy.py, tests/test_link_files.py). Skips the test
when mavproxy.py (the MAVProxy test extra) is not installed.
"""

from __future__ import annotations

import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest


def mavproxy_script() -> Path:
    script = Path(sys.executable).parent / "mavproxy.py"
    if not script.exists():
        script = Path(shutil.which("mavproxy.py") or pytest.skip("mavproxy.py is not installed"))
    return script


class MAVProxy:
    def __init__(self, port: int, state: Path, modules: str, *extra, streamrate: int = 4,
                 interactive: bool = True):
        cmd = [sys.executable, str(mavproxy_script()), f"--master=tcp:127.0.0.1:{port}",
               f"--default-modules={modules}", f"--state-basedir={state}", f"--streamrate={streamrate}", *extra]
        if not interactive:
            cmd.append("--non-interactive")
        self.p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                  text=True, cwd=state, bufsize=1)
        self.lines: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=lambda: [self.lines.put(x) for x in self.p.stdout], daemon=True).start()

    def send(self, command: str) -> None:
        self.p.stdin.write(command + "\n")
        self.p.stdin.flush()

    def expect(self, pattern: str, timeout: float) -> re.Match:
        """First output line (already seen or within ``timeout`` s) matching the regex ``pattern``."""
        rx = re.compile(pattern)
        for line in self.seen:
            m = rx.search(line)
            if m:
                return m
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            self.seen.append(line)
            m = rx.search(line)
            if m:
                return m
        raise AssertionError(f"MAVProxy never printed /{pattern}/; last output:\n" + "".join(self.seen[-30:]))

    def expect_text(self, text: str, timeout: float) -> re.Match:
        return self.expect(re.escape(text), timeout)

    def close(self):
        if self.p.poll() is None:
            try:
                if self.p.stdin:
                    self.send("exit")
                self.p.wait(10)
            except Exception:
                self.p.kill()
                self.p.wait(5)
