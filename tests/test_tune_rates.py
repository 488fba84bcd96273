"""Smoke test of tools/tune_rates.py: a 2-point grid at full speed against a spawned quad-sitl run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_tune_rates_tiny_grid(tmp_path):
    png = tmp_path / "tune.png"
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "tune_rates.py"), "--p", "0.09,0.135", "--d", "0.0036",
                        "--step-s", "1.2", "--settle-s", "0.8", "--speedup", "max", "--png", str(png), "--json"],
                       capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads(r.stdout.strip().splitlines()[-1])
    assert [(row["P"], row["D"]) for row in rows] == [(0.09, 0.0036), (0.135, 0.0036)]
    for row in rows:
        assert row["stable"] and 0.05 < row["rise_s"] < 1.0 and 0 <= row["overshoot_pct"] < 100
        assert row["settle_s"] is not None and abs(row["err_deg"]) < 1.0
    assert rows[1]["overshoot_pct"] < rows[0]["overshoot_pct"]        # more P damps the 15 deg steps here
    assert "Roll rate PID sweep" in r.stdout and png.stat().st_size > 10_000
