"""Golden episode records: a fingerprint of the simulator's behaviour, to prove refactors change nothing.

``python tests/golden/golden.py --write`` recomputes ``records.json`` (do this only in a
commit that *means* to change behaviour, and say why in its message); the test
``tests/test_sim_golden.py`` recomputes the fingerprints and compares them.

A fingerprint is the SHA-256 of the record's JSON (``EpisodeRecord.to_dict()``
without the wall-clock ``timing``, keys sorted; floats written by ``repr``, so
exact). Floating-point results of numpy's vectorised transcendental functions
can differ in the last bit between CPU instruction sets and numpy builds, and a
contact-rich simulation amplifies that, so the file also stores the numpy
version and the CPU features numpy dispatches on.

Where they differ the fingerprint cannot be compared, so the file also keeps
each case's **values**: every metric, and every numeric series sampled at
:data:`SAMPLES` evenly spaced ticks (and its length). On another machine the
test compares those within :data:`RTOL` / :data:`ATOL` (and integer metrics, series
lengths and flags exactly) and names the first series that is off;
they live in ``values.json`` with the environment they were made in, and
``--write-values`` refreshes them without touching the fingerprints.
``python tests/golden/golden.py --spread FEATURES`` measures how far the values move
when numpy dispatches on fewer CPU features (subprocesses with ``NPY_DISABLE_CPU_FEATURES``),
the evidence for the tolerance.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RECORDS = HERE / "records.json"
#: The values compared across machines, with the environment they were made in (compact JSON).
VALUES = HERE / "values.json"

#: Ticks sampled per series for the values compared across machines.
SAMPLES = 17
#: Tolerance of the values across machines: |got - want| <= ATOL + RTOL |want| (SI units: m, rad, s, m/s).
RTOL = 1e-6
ATOL = 1e-6

#: (name, run_episode keyword arguments); kept short so the test costs a few seconds. ``fingerprint_label``
#: (not passed on): the label the record is fingerprinted under. The recipes (issue 16) renamed the shipped
#: combination ``qp:adaptive`` to ``adaptive`` and ``drift_compensation=True`` to ``+estimator``; those cases keep
#: their old label in the fingerprint, so the stored records prove that the rename changed no number.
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
    # added before the episode speed-up (issue 12): every path the speed-up touches - the benchmark's own
    # case, both blends and the adaptive alpha law, both drift models, fixed / ranged / jittered input delay,
    # fixed / ranged visual delay, drift compensation, a controller without agent, the no-series path
    ("doorway-qp-clean", {"scenario": "doorway", "controller": "qp", "seed": 0, "disturbance": {}}),
    ("doorway-qp-noseries", {"scenario": "doorway", "controller": "qp", "seed": 1, "record_series": False,
                             "disturbance": {"delay_s": 0.5, "drift_rad_per_s": 0.1}}),
    ("doorway-qp-adaptive-rotation", {"scenario": "doorway", "controller": "adaptive", "seed": 1,
                                      "fingerprint_label": "qp:adaptive",
                                      "disturbance": {"delay_s": 1.0, "drift_rad_per_s": 0.3,
                                                      "drift_model": "frame-rotation"}}),
    ("doorway-linear-delay2-drift0.5", {"scenario": "doorway", "controller": "linear", "seed": 2,
                                        "disturbance": {"delay_s": 2.0, "drift_rad_per_s": 0.5,
                                                        "visual_delay_s": 0.5}}),
    ("construction-qp-adaptive-jitter", {"scenario": "construction", "controller": "adaptive", "seed": 3,
                                         "fingerprint_label": "qp:adaptive",
                                         "disturbance": {"delay_s": 0.5, "jitter_s": 0.3, "visual_delay_s": 0.5,
                                                         "drift_rad_per_s": 0.3}}),
    ("construction-qp-compensated", {"scenario": "construction", "controller": "qp+estimator", "seed": 6,
                                     "fingerprint_label": "qp",
                                     "disturbance": {"delay_s": 1.0, "drift_rad_per_s": 0.5,
                                                     "drift_model": "frame-rotation"}}),
    ("lab-linear-ranges-rotation", {"scenario": "lab", "controller": "linear", "seed": 4,
                                    "disturbance": {"delay_range_s": [0.5, 1.5], "visual_delay_range_s": [0.5, 1.5],
                                                    "drift_rad_per_s": 0.3, "drift_model": "frame-rotation"}}),
    ("lab-qp-adaptive-drift0.5", {"scenario": "lab", "controller": "adaptive", "seed": 6,
                                  "fingerprint_label": "qp:adaptive",
                                  "disturbance": {"delay_s": 2.0, "drift_rad_per_s": 0.5}}),
    ("lab-operator-cbf", {"scenario": "lab", "controller": "operator-cbf", "seed": 7,
                          "disturbance": {"delay_s": 0.5, "visual_delay_s": 0.5}}),
    ("construction-linear-stop-bias", {"scenario": "construction", "controller": "linear-stop", "seed": 8,
                                       "disturbance": {"yaw_bias_rad_per_s": 0.3, "delay_s": 1.0}}),
]


def environment() -> dict[str, Any]:
    """numpy version and the CPU features its dispatch uses on this machine (what study folders record too)."""
    from bsc_qp.study.store import environment as study_environment

    return study_environment()


def record_dict(kwargs: dict[str, Any]) -> dict[str, Any]:
    """One episode's deterministic record as a JSON-able dict (``to_dict()`` without ``timing``)."""
    from bsc_qp.sim import Disturbance, run_episode

    kw = dict(kwargs)
    label = kw.pop("fingerprint_label", None)
    kw["disturbance"] = Disturbance.from_dict(kw.get("disturbance", {}))
    d = run_episode(**kw).to_dict()
    d.pop("timing")
    if label is not None:  # a case whose controller was renamed, fingerprinted under its old label (see CASES)
        d["controller"] = label
    return d


def _sha(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, allow_nan=False).encode()).hexdigest()


def fingerprint_of(d: dict[str, Any]) -> str:
    """SHA-256 of a record dict from :func:`record_dict`."""
    return _sha(d)


def parts_of(d: dict[str, Any]) -> dict[str, str]:
    """Short SHA-256 per part of a record dict (each top-level key; each series and metric on its own), so a
    changed fingerprint names what changed."""
    out = {k: _sha(v)[:16] for k, v in d.items() if k not in ("series", "metrics")}
    out.update({f"series.{k}": _sha(v)[:16] for k, v in d["series"].items()})
    out.update({f"metrics.{k}": _sha(v)[:16] for k, v in d["metrics"].items()})
    return out


def fingerprint(kwargs: dict[str, Any]) -> str:
    """SHA-256 of one episode's deterministic record."""
    return fingerprint_of(record_dict(kwargs))


def changed_parts(name: str, d: dict[str, Any], stored: dict[str, Any]) -> list[str]:
    """The parts of case ``name``'s record dict ``d`` that differ from the stored ones (all, if none stored)."""
    want = stored.get("parts", {}).get(name, {})
    got = parts_of(d)
    return sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))


def values_of(d: dict[str, Any]) -> dict[str, Any]:
    """The values compared across machines: metrics, and each numeric series' length and samples."""
    out: dict[str, Any] = {f"metrics.{k}": v for k, v in d["metrics"].items()}
    for key, series in d["series"].items():
        if not series or not all(isinstance(v, (int, float)) for v in series[:1]):
            continue
        out[f"series.{key}"] = {"n": len(series), "values": [series[i] for i in sample_ticks(len(series))]}
    return out


def sample_ticks(n: int) -> list[int]:
    """The :data:`SAMPLES` evenly spaced ticks (first and last included) of a series of ``n`` ticks."""
    return sorted({round(i * (n - 1) / (SAMPLES - 1)) for i in range(SAMPLES)}) if n > 1 else [0]


def _close(got: Any, want: Any, rtol: float, atol: float) -> bool:
    if isinstance(want, bool) or isinstance(got, bool) or isinstance(want, int) and isinstance(got, int):
        return got == want
    if isinstance(want, float) and isinstance(got, (int, float)):
        if math.isnan(want) or math.isnan(got) or math.isinf(want) or math.isinf(got):
            return repr(float(got)) == repr(want)
        return abs(got - want) <= atol + rtol * abs(want)
    return got == want


def compare_values(d: dict[str, Any], want: dict[str, Any], rtol: float = RTOL, atol: float = ATOL) -> list[str]:
    """What differs between a record dict's values and the stored ones, one line per series or metric."""
    got = values_of(d)
    problems = []
    for key in sorted(set(want) | set(got)):
        if key not in got or key not in want:
            problems.append(f"{key}: {'missing' if key not in got else 'not stored'}")
            continue
        g, w = got[key], want[key]
        if isinstance(w, dict):
            if g["n"] != w["n"]:
                problems.append(f"{key}: {g['n']} ticks, stored {w['n']}")
                continue
            for tick, gv, wv in zip(sample_ticks(w["n"]), g["values"], w["values"], strict=True):
                if not _close(gv, wv, rtol, atol):
                    problems.append(f"{key}: tick {tick}: {gv!r}, stored {wv!r}")
                    break
        elif not _close(g, w, rtol, atol):
            problems.append(f"{key}: {g!r}, stored {w!r}")
    return problems


def write_values() -> None:
    """Rewrite :data:`VALUES` from this machine (the fingerprints in :data:`RECORDS` are left as they are)."""
    values = {name: values_of(record_dict(kw)) for name, kw in CASES}
    VALUES.write_text(json.dumps({"environment": environment(), "samples": SAMPLES, "values": values},
                                 separators=(",", ":")) + "\n")


def spread(features: str) -> dict[str, float]:
    """Largest relative change of each case's values when numpy dispatches without ``features``.

    Runs the cases in a subprocess with ``NPY_DISABLE_CPU_FEATURES=features`` and compares with this process.
    """
    import os
    import subprocess

    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import golden; "
            "print(json.dumps({n: golden.values_of(golden.record_dict(kw)) for n, kw in golden.CASES}))")
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": features}
    other = json.loads(subprocess.run([sys.executable, "-c", code, str(HERE)], env=env, check=True,
                                      capture_output=True, text=True).stdout)
    out = {}
    for name, kw in CASES:
        here = values_of(record_dict(kw))
        worst = 0.0
        for key, w in here.items():
            g = other[name].get(key)
            pairs = zip(g["values"], w["values"], strict=False) if isinstance(w, dict) else [(g, w)]
            for a, b in pairs:
                if isinstance(a, float) and isinstance(b, float) and math.isfinite(a) and math.isfinite(b):
                    worst = max(worst, abs(a - b) / max(abs(b), 1.0))
        out[name] = worst
    return out


def compute() -> tuple[dict[str, str], dict[str, dict[str, str]]]:
    """Fingerprints and per-part fingerprints of every case."""
    records, parts = {}, {}
    for name, kw in CASES:
        d = record_dict(kw)
        records[name], parts[name] = fingerprint_of(d), parts_of(d)
    return records, parts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rewrite records.json")
    ap.add_argument("--write-values", action="store_true",
                    help="rewrite only the values compared across machines (and their environment)")
    ap.add_argument("--spread", default=None, metavar="FEATURES",
                    help="measure the values' change with NPY_DISABLE_CPU_FEATURES=FEATURES (e.g. 'AVX512F AVX512CD')")
    args = ap.parse_args(argv)
    if args.spread is not None:
        for name, worst in spread(args.spread).items():
            print(f"{name}: largest relative change {worst:.3g}")
        return 0
    if args.write_values:
        write_values()
        print(f"wrote {VALUES}")
        return 0
    got, parts = compute()
    if args.write:
        RECORDS.write_text(json.dumps({"environment": environment(), "records": got, "parts": parts}, indent=1)
                           + "\n")
        write_values()
        print(f"wrote {RECORDS}")
        return 0
    stored = json.loads(RECORDS.read_text())
    want = stored["records"]
    bad = [k for k in want if got.get(k) != want[k]]
    for k in bad:
        old = stored.get("parts", {}).get(k, {})
        print(f"changed: {k}: {', '.join(p for p in sorted(parts[k]) if old.get(p) != parts[k][p])}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent.parent))
    sys.exit(main())
