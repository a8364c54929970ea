"""Conditions, run seeds and run specs: the pieces every planned run is made of.

A *run* is one episode of the simulator: one simulated operator, one scenario,
one condition (disturbance set-up), one controller. The studies and sweeps are
*planned* from their files by :func:`bsc_qp.study.sweep.plan_sweep` (the one
planner) and executed by :mod:`bsc_qp.study.runner`; this module holds what
the plans are made of.

The paper's studies ship as sweep files (``bsc_qp/study/studies/*.json``):

* ``validation.json`` (paper Sec. IV, "doorway traversal", n = 12 volunteers,
  8 runs each): manual, BSC, BSC + delay {0.5, 1.0, 2.0} s, BSC + odometry drift
  {0.1, 0.3, 0.5} rad/s (paper Table I), in a random order per operator.
* ``dynamic.json`` (paper Sec. V, n = 14, 7 in the construction area and 7 in the
  lab): manual vs BSC with input and visual delay of 0.5-1.5 s (the paper's
  measured range) and drift from a defective IMU (the paper could not control
  it; here 0.1 rad/s, :data:`DYNAMIC_DRIFT_RAD_PER_S`).

:data:`VALIDATION_CONDITIONS`, :data:`DYNAMIC_DELAY_RANGE_S` and
:data:`DYNAMIC_DRIFT_RAD_PER_S` are read from those files (one copy).

Pairing. Every BSC condition is run once for each controller under test
(``qp``, ``linear``, ``linear-angular``) with the *same* seed; the manual run
happens once per operator. A run's seed is derived from (study, study seed,
operator index, condition) only, never from the controller, so controller
comparisons are exactly paired: same operator, same operator noise, same
scenario randomisation.

Order. The order of an operator's conditions is drawn from a seeded RNG
(:func:`session_order`) and recorded (column ``order``, 1-based). Each run's
operator traits follow the session position (learning, fatigue, run-to-run
variability seeded by the run's seed; :mod:`bsc_qp.sim.population`), so the
order matters; the traits never depend on the controller.

Replications. ``replicates = R`` repeats the whole study R times with the *same*
simulated operators (base traits and session effects drawn once from the study
seed) and new run seeds and session orders: replicate 0 is exactly the
unreplicated study, replicate r > 0 derives its seeds from (study, study seed,
operator, condition, r) (:func:`derive_seed`). Every replicate is a fresh session
(learning starts again at its first run). So the spread of one operator's runs of
a condition across replications is within-operator variability, and the rejection
rate of a test over replications says how often the verdict survives new run
noise and a new session order with the same volunteers. Pairing is kept inside
each replicate (the seed never depends on the controller).
"""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import Checker, integer

__all__ = [
    "BSC_CONTROLLERS",
    "CONDITION_KEYS",
    "DYNAMIC_DELAY_RANGE_S",
    "DYNAMIC_DRIFT_RAD_PER_S",
    "STUDIES",
    "STUDIES_DIR",
    "Condition",
    "RunSpec",
    "VALIDATION_CONDITIONS",
    "derive_seed",
    "make_disturbance",
    "parse_condition",
    "parse_controllers",
    "expand_controllers",
    "session_order",
    "shipped_study",
]

#: Blending controllers a BSC condition is run with (simulator controller names).
BSC_CONTROLLERS: tuple[str, ...] = ("qp", "linear", "linear-angular")

#: Folder of the shipped study files (``<name>.json``, sweep files: :mod:`bsc_qp.study.sweep`).
STUDIES_DIR: Path = Path(__file__).resolve().with_name("studies")
#: The shipped studies (``STUDIES_DIR/<name>.json``), in report order; ``bsc-qp study NAME`` runs one.
STUDIES: tuple[str, ...] = ("validation", "dynamic")


@dataclass(frozen=True)
class Condition:
    """One experimental condition: which controller family and which disturbance.

    Attributes:
        name: Short label used in files and tables, e.g. ``"delay_1.0"``.
        manual: True for the manual (no shared control) condition; it runs once per
            operator with the simulator's ``manual`` controller. False = a BSC condition,
            run once per blending controller.
        delay_s: Fixed operator-input latency [s].
        delay_range_s: Per-message uniform input latency [s] or None.
        visual_delay_s: Fixed visual-feedback delay [s].
        visual_delay_range_s: Per-message uniform visual delay [s] or None.
        drift_rad_per_s: Odometry drift rate [rad/s] (the odometry heading error grows at this rate).
        drift_model: How the odometry drifts (``bsc_qp.sim.disturbances.DRIFT_MODELS``): ``"gyro-bias"``
            (default; dead reckoning with a biased gyro) or ``"frame-rotation"``.
    """

    name: str
    manual: bool = False
    delay_s: float = 0.0
    delay_range_s: tuple[float, float] | None = None
    visual_delay_s: float = 0.0
    visual_delay_range_s: tuple[float, float] | None = None
    drift_rad_per_s: float = 0.0
    drift_model: str = "gyro-bias"


#: Keys of one entry of a sweep file's ``conditions`` (the fields of :class:`Condition`).
CONDITION_KEYS: tuple[str, ...] = ("name", "manual", "delay_s", "delay_range_s", "visual_delay_s",
                                   "visual_delay_range_s", "drift_rad_per_s", "drift_model")


def _delay_range(check: Checker, key: str, value: Any, maximum: float) -> tuple[float, float] | None:
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2:
        raise check.error(key, value, "expected [min, max] in seconds, or null")
    lo, hi = (check.number(f"{key}[{i}]", v, minimum=0.0, maximum=maximum, unit="s") for i, v in enumerate(value))
    if lo > hi:
        raise check.error(key, value, "min must be <= max")
    return (lo, hi)


def parse_condition(check: Checker, key: str, entry: Any, *, max_latency_s: float = math.inf,
                    max_rate_rad_per_s: float = math.inf, drift_models: Sequence[str] | None = None) -> Condition:
    """One checked entry of a sweep file's ``conditions`` (keys :data:`CONDITION_KEYS`, the :class:`Condition` fields).

    Args:
        check: The file's checker (its errors name the file).
        key: The entry's name in messages, e.g. ``conditions[2]``.
        entry: The entry (a mapping; ``name`` required, every other key defaults as in :class:`Condition`).
        max_latency_s: Largest delay [s] (``bsc_qp.sim.disturbances.MAX_LATENCY_S`` in a sweep).
        max_rate_rad_per_s: Largest drift magnitude [rad/s].
        drift_models: Accepted drift models (None: any string).

    Raises:
        ValueError: ``check``'s error naming ``key.<field>`` and the bad value.
    """
    data = check.mapping(key, entry, CONDITION_KEYS)
    if "name" not in data:
        raise check.error(f"{key}.name", None, "missing required key")
    delay, vis = (check.number(f"{key}.{k}", data.get(k, 0.0), minimum=0.0, maximum=max_latency_s, unit="s")
                  for k in ("delay_s", "visual_delay_s"))
    for fixed, ranged in (("delay_s", "delay_range_s"), ("visual_delay_s", "visual_delay_range_s")):
        if data.get(fixed) and data.get(ranged) is not None:
            raise check.error(f"{key}.{ranged}", data[ranged], f"give {fixed} or {ranged}, not both (a range replaces "
                              "the fixed delay)")
    return Condition(
        name=check.text(f"{key}.name", data["name"], identifier=True),
        manual=check.flag(f"{key}.manual", data.get("manual", False)),
        delay_s=delay,
        delay_range_s=_delay_range(check, f"{key}.delay_range_s", data.get("delay_range_s"), max_latency_s),
        visual_delay_s=vis,
        visual_delay_range_s=_delay_range(check, f"{key}.visual_delay_range_s", data.get("visual_delay_range_s"),
                                          max_latency_s),
        drift_rad_per_s=check.number(f"{key}.drift_rad_per_s", data.get("drift_rad_per_s", 0.0),
                                     magnitude=max_rate_rad_per_s, unit="rad/s"),
        drift_model=check.text(f"{key}.drift_model", data.get("drift_model", "gyro-bias"), choices=drift_models),
    )


def shipped_study(name: str) -> Path:
    """The shipped sweep file of a study (``bsc_qp/study/studies/<name>.json``).

    Raises:
        ValueError: No such study (the message lists the shipped ones).
    """
    path = STUDIES_DIR / f"{name}.json"
    if not isinstance(name, str) or "/" in name or not path.is_file():
        raise ValueError(f"unknown study {name!r}; choose from {list(STUDIES)}")
    return path


def _shipped_conditions(name: str) -> tuple[Condition, ...]:
    """The conditions of a shipped study file (checked in full when the file is planned)."""
    data = json.loads(shipped_study(name).read_text())
    check = Checker(lambda k, v, why: ValueError(f"{shipped_study(name)}: {k}={v!r} is invalid: {why}"))
    return tuple(parse_condition(check, f"conditions[{i}]", c) for i, c in enumerate(data["conditions"]))


#: Paper Table I: the eight runs of each volunteer in the validation study (``studies/validation.json``).
VALIDATION_CONDITIONS: tuple[Condition, ...] = _shipped_conditions("validation")

_DYNAMIC_BSC = _shipped_conditions("dynamic")[-1]
#: Delay range of the dynamic study [s], paper Sec. V ("the delay had a range of 0.5s-1.5s")
#: (``studies/dynamic.json``).
DYNAMIC_DELAY_RANGE_S: tuple[float, float] = _DYNAMIC_BSC.delay_range_s or (0.0, 0.0)

#: Odometry drift in the dynamic study [rad/s] (``studies/dynamic.json``). The paper had a defective IMU but no
#: measured drift rate; 0.1 rad/s is the smallest rate of its validation study (Table I).
DYNAMIC_DRIFT_RAD_PER_S: float = _DYNAMIC_BSC.drift_rad_per_s


@dataclass(frozen=True)
class RunSpec:
    """Everything needed to execute one run (picklable, sent to worker processes).

    Attributes:
        study: Study name (``"validation"``, ``"dynamic"``, or a benchmark name).
        operator: Operator index (0-based) within the study.
        scenario: Simulator scenario name.
        condition: The condition.
        controller: Simulator controller name (``"manual"``, ``"qp"``, ...).
        seed: Episode seed given to the simulator.
        order: 1-based position of this run in the operator's session (0: no session, a sweep grid's run).
        operator_params: The simulated operator's parameters on this run (``OperatorParams``, after the session
            effects) or None for the simulator default.
        replicate: 0-based replication index (0 = the unreplicated study).
    """

    study: str
    operator: int
    scenario: str
    condition: Condition
    controller: str
    seed: int
    order: int
    operator_params: Any = field(default=None, compare=False)
    replicate: int = 0

    @property
    def key(self) -> tuple[str, int, str, str, int]:
        """Resume key: (study, operator, condition, controller, seed)."""
        return (self.study, self.operator, self.condition.name, self.controller, self.seed)

    @property
    def file_stem(self) -> str:
        """File-name stem of this run's saved path under ``DIR/runs/``."""
        return f"{self.study}_op{self.operator:02d}_{self.condition.name}_{self.controller}_{self.seed}"


def _entropy(study_seed: int, operator: int, tag: int, replicate: int) -> list[int]:
    """SeedSequence entropy; replicate 0 keeps the unreplicated study's three words exactly.

    A replicate r > 0 appends r (a trailing 0 would hash like no word, hence r = 0 has none).
    """
    integer("replicate", replicate, minimum=0)
    words = [int(study_seed), int(operator), tag]
    return words if int(replicate) == 0 else [*words, int(replicate)]


def derive_seed(study: str, study_seed: int, operator: int, condition: str, replicate: int = 0) -> int:
    """Seed of one run, from the study, study seed, operator index, condition name and replicate.

    The controller is deliberately *not* an input, so runs that differ only in the
    controller share a seed (exact pairing). ``replicate = 0`` gives the seeds of the
    unreplicated study (unchanged since before replications existed).

    Returns:
        An integer in [0, 2**31).

    Raises:
        ValueError: ``replicate`` is negative.
    """
    tag = zlib.crc32(f"{study}:{condition}".encode())
    entropy = _entropy(study_seed, operator, tag, replicate)
    state = np.random.SeedSequence(entropy).generate_state(1, dtype=np.uint32)
    return int(state[0] >> 1)


def session_order(study: str, study_seed: int, operator: int, n: int, replicate: int = 0) -> list[int]:
    """Seeded random 1-based session positions of an operator's ``n`` runs (in plan order) in one replicate.

    Returns:
        ``order[k]`` = the position at which run ``k`` happens (a permutation of 1..n).
    """
    tag = zlib.crc32(f"{study}:order".encode())
    rng = np.random.default_rng(_entropy(study_seed, operator, tag, replicate))
    perm = rng.permutation(n)  # perm[k] = index of the condition run at position k
    order = [0] * n
    for position, idx in enumerate(perm):
        order[int(idx)] = position + 1
    return order


def parse_controllers(text: str | Sequence[str]) -> tuple[str, ...]:
    """Parse ``"qp,linear"`` (or a sequence) into validated BSC controller names.

    Any spec of :mod:`bsc_qp.recipes` (``qp``, ``qp+estimator``, ``adaptive``, ``mymod:make``, ...) but
    ``manual`` (the studies' manual condition runs it anyway).

    Raises:
        ValueError: On a spec that does not parse (the message says what a spec may be) or an empty list.
    """
    from ..exceptions import ConfigurationError
    from ..recipes import parse

    names = [s.strip() for s in (text.split(",") if isinstance(text, str) else text) if s.strip()]
    if not names:
        raise ValueError(f"no controller given; choose from {list(BSC_CONTROLLERS)}")
    for name in names:
        try:
            recipe = parse(name)
        except ConfigurationError as exc:
            raise ValueError(f"unknown controller {name!r}: {exc}") from None
        if recipe.base == "manual":
            raise ValueError(f"{name!r}: manual is the studies' own condition, not a BSC controller")
    return tuple(dict.fromkeys(names))


def expand_controllers(condition: Condition, controllers: Sequence[str]) -> tuple[str, ...]:
    """Simulator controllers a condition runs with: ``("manual",)`` or the BSC controllers."""
    return ("manual",) if condition.manual else tuple(controllers)


def make_disturbance(condition: Condition) -> Any:
    """The simulator's ``Disturbance`` for a condition."""
    from bsc_qp.sim.runner import Disturbance

    return Disturbance(
        delay_s=condition.delay_s,
        delay_range_s=condition.delay_range_s,
        visual_delay_s=condition.visual_delay_s,
        visual_delay_range_s=condition.visual_delay_range_s,
        drift_rad_per_s=condition.drift_rad_per_s,
        drift_model=condition.drift_model,
    )
