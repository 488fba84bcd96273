"""`model init` on the real logs of ../shared/reallogs: a model, or one line and exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

REAL = Path(__file__).resolve().parents[2] / "shared" / "reallogs"
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason=f"real logs not found at {REAL}")


@pytest.mark.parametrize("name, expect", [
    ("real_copter462_pixhawk4_quad_trunc80k.bin", "s of flight"),      # 0.4 s on the ground
    ("sitl_copter470dev_plus_matlabjson.BIN", "s of flight"),
])
def test_a_log_without_a_flight_is_one_line_and_exit_2(name, expect, tmp_path, capsys):
    from quad_sitl.cli.main import main

    if not (REAL / name).exists():
        pytest.skip(f"{name} not in {REAL}")
    out = tmp_path / "m.toml"
    assert main(["model", "init", str(REAL / name), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and expect in err[0], err
    assert not out.exists()


def test_the_fmuv5_flight_gives_a_model_with_its_own_params(tmp_path, capsys):
    from quad_sitl.analysis.model import load_model
    from quad_sitl.cli.main import main

    log = REAL / "real_copter364_fmuv5_quad.bin"
    if not log.exists():
        pytest.skip(f"{log} absent")
    out = tmp_path / "m.toml"
    assert main(["model", "init", str(log), "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    m = load_model(out)
    assert m.vehicle.frame == "quad_x"
    text = out.read_text()
    assert "log param" in text and "assumed:" in text
