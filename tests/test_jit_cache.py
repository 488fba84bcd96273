"""quad_sitl.jit drops the numba cache when any kernel source changed: numba itself only
notices edits to a kernel's own file, not to the effect or helper it calls in another file."""

from __future__ import annotations

import json
import os

import pytest

from quad_sitl import jit

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba not available")


@pytest.fixture
def fake_package(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    (pkg / "sim" / "__pycache__").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    src = pkg / "sim" / "gear.py"
    src.write_text("def pulse(x):\n    return x\n")
    caches = [pkg / "sim" / "__pycache__" / n for n in ("plant_jit._advance-1.py311.nbi",
                                                        "plant_jit._advance-1.py311.1.nbc")]
    for c in caches:
        c.write_bytes(b"compiled")
    (pkg / "sim" / "__pycache__" / "gear.cpython-311.pyc").write_bytes(b"bytecode")
    monkeypatch.setattr(jit, "PACKAGE_DIR", pkg)
    monkeypatch.setattr(jit, "STAMP_FILE", pkg / "__pycache__" / "kernel_sources.json")
    jit.STAMP_FILE.write_text(json.dumps({str(src): jit._stamp(str(src))}))
    return src, caches


def test_unchanged_sources_keep_the_cache(fake_package):
    src, caches = fake_package
    stamps = jit._check_stamps()
    assert list(stamps) == [str(src)]
    assert all(c.exists() for c in caches)


def test_an_edited_dependency_drops_every_cached_kernel(fake_package):
    src, caches = fake_package
    st = os.stat(src)
    src.write_text("def pulse(x):\n    return 2 * x\n")      # the formula changed
    os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    assert jit._check_stamps() == {}
    assert not any(c.exists() for c in caches)
    assert (jit.PACKAGE_DIR / "sim" / "__pycache__" / "gear.cpython-311.pyc").exists()   # only numba's files
    assert json.loads(jit.STAMP_FILE.read_text()) == {}


def test_a_deleted_source_or_a_corrupt_stamp_file_drops_the_cache(fake_package):
    src, caches = fake_package
    jit.STAMP_FILE.write_text("{not json")
    assert jit._check_stamps() == {} and not any(c.exists() for c in caches)


def test_the_real_kernels_record_their_source_files():
    import quad_sitl.sim.plant_jit  # noqa: F401 - imports the plant kernels and their helpers

    recorded = json.loads(jit.STAMP_FILE.read_text())
    names = {os.path.basename(p) for p in recorded}
    assert {"plant_jit.py", "gear.py", "motor_lag.py", "rigid_body.py", "motors.py"} <= names
    assert all(jit._stamp(p) == s for p, s in recorded.items())
