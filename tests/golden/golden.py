"""Golden episode records: a fingerprint of the simulator's behaviour, to prove refactors change nothing.

``python tests/golden/golden.py --write`` recomputes ``records.json`` (do this only in a
commit that *means* to change behaviour, and say why in its message); the test
``tests/test_sim_golden.py`` recomputes the fingerprints and compares them.

A fingerprint is the SHA-256 of the record's JSON (``EpisodeRecord.to_dict()``
without the wall-clock ``timing``, keys sorted; floats written by ``repr``, so
exact). Floating-point results of numpy's vectorised transcendental functions
can differ in the last bit between CPU instruction sets and numpy builds, and a
contact-rich simulation amplifies that, so the file also stores the numpy
version and the CPU features numpy dispatches on; where they differ the test
skips (the in-process same-seed test still runs everywhere).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RECORDS = HERE / "records.json"

#: (name, run_episode keyword arguments); kept short so the test costs a few seconds.
CASES: list[tuple[str, dict[str, Any]]] = [
    ("doorway-qp-delay1-drift0.3", {"scenario": "doorway", "controller": "qp", "seed": 0,
                                     "disturbance": {"delay_s": 1.0, "drift_rad_per_s": 0.3}}),
    ("doorway-manual-delay0.5", {"scenario": "doorway", "controller": "manual", "seed": 3,
                                 "disturbance": {"delay_s": 0.5}}),
    ("doorway-linear-angular-bias", {"scenario": "doorway", "controller": "linear-angular", "seed": 4,
                                     "disturbance": {"yaw_bias_rad_per_s": 0.3}}),
    ("construction-linear-range", {"scenario": "construction", "controller": "linear", "seed": 1,
                                   "disturbance": {"delay_range_s": [0.5, 1.5], "visual_delay_s": 0.5,
                                                   "drift_rad_per_s": 0.1}}),
    ("lab-qp-dynamic", {"scenario": "lab", "controller": "qp", "seed": 2,
                        "disturbance": {"delay_range_s": [0.5, 1.5], "visual_delay_range_s": [0.5, 1.5],
                                        "drift_rad_per_s": 0.1}}),
    ("lab-autonomy", {"scenario": "lab", "controller": "autonomy", "seed": 5, "disturbance": {}}),
]


def environment() -> dict[str, Any]:
    """numpy version and the CPU features its dispatch uses on this machine."""
    import numpy as np

    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as feats
    return {"numpy": np.__version__, "cpu_features": sorted(k for k, v in feats.items() if v)}


def fingerprint(kwargs: dict[str, Any]) -> str:
    """SHA-256 of one episode's deterministic record."""
    from bsc_qp.sim import Disturbance, run_episode

    kw = dict(kwargs)
    kw["disturbance"] = Disturbance.from_dict(kw.get("disturbance", {}))
    d = run_episode(**kw).to_dict()
    d.pop("timing")
    text = json.dumps(d, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def compute() -> dict[str, str]:
    """Fingerprints of every case."""
    return {name: fingerprint(kw) for name, kw in CASES}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite records.json")
    args = ap.parse_args(argv)
    got = compute()
    if args.write:
        RECORDS.write_text(json.dumps({"environment": environment(), "records": got}, indent=1) + "\n")
        print(f"wrote {RECORDS}")
        return 0
    want = json.loads(RECORDS.read_text())["records"]
    bad = [k for k in want if got.get(k) != want[k]]
    for k in bad:
        print(f"changed: {k}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent.parent))
    sys.exit(main())
