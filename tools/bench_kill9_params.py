#!/usr/bin/env python3
"""kill -9 during parameter writes: how many acknowledged sets are lost, and is the file whole?

    python tools/bench_kill9_params.py [--runs 20] [--rate-hz 200] [--seed 1] [--json]

Each run starts `quad-sitl run --speedup 1` on a fresh state dir; a pymavlink client sends
PARAM_SETs to 20 FLOAT params (every value distinct) at ``--rate-hz`` and records when each is
echoed (PARAM_VALUE). After a seeded random 1-4 s the emulator is killed with SIGKILL. Then the
saved file is parsed (quad_sitl.params.files) and loaded by a fresh ParamStore: a set counts as
lost when it was echoed but the file holds an older value of that param. ParamStore saves at
most ``SAVE_DELAY_S`` (0.5 s) after a set, so the loss is bounded by the sets echoed in the last
window before the kill; the file must never be torn.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sitl_process import REPO, SitlRun, free_port, gcs, wait_heartbeat  # noqa: E402

sys.path.insert(0, str(REPO))
from quad_sitl.params.files import parse_param_file  # noqa: E402
from quad_sitl.params.store import SAVE_DELAY_S, STATE_FILE, ParamStore, float32  # noqa: E402

N_PARAMS = 20


def targets() -> list:
    store = ParamStore()
    return [p for p in store.table if p.type == "FLOAT" and p.hi - p.lo >= 1.0][:N_PARAMS]


def value_of(p, k: int) -> float:
    """The k-th value written to param p: distinct for k < 1000, inside its range."""
    return float32(p.lo + (p.hi - p.lo) * ((k % 1000) + 1) / 1002)


def one_run(rng: random.Random, rate_hz: float) -> dict:
    params = targets()
    port = free_port()
    with tempfile.TemporaryDirectory() as d:
        state = Path(d)
        run = SitlRun(state, "--master", f"udpin:127.0.0.1:{port}", "--out", "none", "--no-log")
        m = gcs(f"udpout:127.0.0.1:{port}")
        wait_heartbeat(m)
        sent: dict = {p.name: [] for p in params}            # name -> [value] in send order
        acked: dict = {p.name: {} for p in params}           # name -> {index: wall time of the echo}
        kill_after = rng.uniform(1.0, 4.0)
        start = time.monotonic()
        k, next_send = 0, start
        while time.monotonic() - start < kill_after:
            now = time.monotonic()
            if now >= next_send:
                p = params[k % len(params)]
                v = value_of(p, len(sent[p.name]))
                sent[p.name].append(v)
                m.mav.param_set_send(1, 1, p.name.encode(), v, 9)
                k += 1
                next_send += 1.0 / rate_hz
            msg = m.recv_match(type="PARAM_VALUE", blocking=False)
            while msg is not None:
                name = msg.param_id
                if name in sent:
                    for i in range(len(sent[name]) - 1, -1, -1):
                        if sent[name][i] == float32(msg.param_value):
                            acked[name].setdefault(i, time.monotonic())
                            break
                msg = m.recv_match(type="PARAM_VALUE", blocking=False)
            time.sleep(0.0005)
        run.kill9()
        killed = time.monotonic()
        m.close()
        path = state / STATE_FILE
        try:
            on_disk = {n: v for n, v, _ in parse_param_file(path)} if path.exists() else {}
            torn = False
        except Exception:
            on_disk, torn = {}, True
        warnings = ParamStore(state_dir=state).warnings if not torn else ["unparseable"]
    lost, ages = 0, []
    for p in params:
        vals, disk = sent[p.name], on_disk.get(p.name)
        saved_i = -1
        if disk is not None:
            saved_i = max((i for i, v in enumerate(vals) if math.isclose(v, disk, rel_tol=1e-6)), default=-1)
        for i, t in acked[p.name].items():
            if i > saved_i:
                lost += 1
                ages.append(killed - t)
    return {"kill_after_s": round(kill_after, 2), "sets_sent": k, "sets_acked": sum(len(a) for a in acked.values()),
            "lost": lost, "oldest_lost_age_s": round(max(ages), 3) if ages else 0.0, "torn": torn,
            "load_warnings": len(warnings)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--rate-hz", type=float, default=200.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rng = random.Random(a.seed)
    runs = [one_run(rng, a.rate_hz) for _ in range(a.runs)]
    total = {"runs": len(runs), "sets_acked": sum(r["sets_acked"] for r in runs), "lost": sum(r["lost"] for r in runs),
             "runs_with_loss": sum(r["lost"] > 0 for r in runs), "torn_files": sum(r["torn"] for r in runs),
             "oldest_lost_age_s": max(r["oldest_lost_age_s"] for r in runs), "save_delay_s": SAVE_DELAY_S}
    if a.json:
        print(json.dumps({"total": total, "runs": runs}))
    else:
        for r in runs:
            print(r)
        print(f"{total['runs']} kill -9: {total['lost']} of {total['sets_acked']} echoed sets lost "
              f"({total['runs_with_loss']} runs with a loss), oldest lost set echoed {total['oldest_lost_age_s']} s "
              f"before the kill (debounce {SAVE_DELAY_S} s), torn files {total['torn_files']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
