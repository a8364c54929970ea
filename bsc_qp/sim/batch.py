"""Lockstep batches: B episodes advanced tick by tick in one process, for sweeps and studies.

:class:`EpisodeBatch` holds B :class:`~bsc_qp.sim.episode.Episode` objects and advances every running one by
one control tick per :meth:`EpisodeBatch.tick`; an episode that finishes (or raises) drops out, the others go
on. :func:`run_episodes` builds the episodes from ``run_episode`` keyword sets and yields each record as its
episode ends. With ``BSC_QP_BATCH=B`` (B > 1) the study runner (:mod:`bsc_qp.study.runner`) hands it chunks of
B runs, in this process, in each worker of the local pool and on every Dask worker; the default, 1
(:data:`DEFAULT_BATCH_SIZE`), runs one episode at a time, because that measured faster here.

What is batched. The laser ray cast: the episodes whose scanners have the same beams (and run the compiled
kernels) are cast in one call of the kernel's batch form (their wall faces and circles stacked once per batch,
the people's rows refreshed per tick). Everything else of a tick - the scan noise, the operator, the DWA agent,
the core tick loop and the QP, pymunk's physics, the recorder - runs per episode, in the episode's own objects,
because measurement showed nothing more to gain: ``docs/simulator.md`` (Batches) has the profile and the figures.

Equality. Each episode owns its random streams, world and objects; the batched cast does each episode's IEEE
operations in the same order as its single call (``tests/test_sim_kernels.py``), and the heading's cos and sin
come from ``math`` as in the single cast. So a batched episode's record is the same episode's record run
alone, bit for bit (``tests/test_sim_batch.py`` checks series, metrics, statuses, events); only wall-clock
timings differ (``timing["wall_s"]`` is the episode's own time: its set-up, its ticks, its share of the
batched casts and its record).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from ..types import Pose2D
from .episode import Episode
from .record import EpisodeRecord
from .sensors import BatchCast

__all__ = ["BATCH_ENV", "DEFAULT_BATCH_SIZE", "EpisodeBatch", "batch_size", "run_episodes"]

#: Episodes per lockstep batch of sweeps and studies by default: 1, one episode after the other. Measured
#: (``benchmarks/bench_batch.py``, ``benchmarks/results/bench_batch.json``): lockstep took more CPU time per
#: simulated second than one episode at a time at every batch size tried (2, 4, 16; ~25 % more at 16), because
#: the batched ray cast saves ~2 us per episode tick while switching between B episodes' state every tick costs
#: the CPU caches more (an episode's live state is ~250 kB, a core's L2 cache 1 MB here). ``docs/simulator.md``
#: (Batches) has the figures.
DEFAULT_BATCH_SIZE: int = 1

#: Environment variable that sets the batch size of sweeps and studies (``1``: one episode at a time).
BATCH_ENV: str = "BSC_QP_BATCH"


def batch_size(environ: Mapping[str, str] | None = None) -> int:
    """Episodes per batch: ``BSC_QP_BATCH`` when set (an integer >= 1), else :data:`DEFAULT_BATCH_SIZE`.

    Raises:
        ValueError: ``BSC_QP_BATCH`` is not an integer >= 1 (the value is named).
    """
    text = (os.environ if environ is None else environ).get(BATCH_ENV, "").strip()
    if not text:
        return DEFAULT_BATCH_SIZE
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ValueError(f"{BATCH_ENV}={text!r}: expected an integer >= 1 (episodes per lockstep batch)")
    return value


class EpisodeBatch:
    """Episodes advanced in lockstep (see the module docstring).

    Args:
        episodes: The episodes (already built; any that are finished are dropped at the first tick).

    Attributes:
        casts: Batched ray-cast kernel calls made so far (one per group of episodes with the same beams, per
            tick, when the group holds at least two).
    """

    def __init__(self, episodes: Sequence[Episode]) -> None:
        self._running: list[tuple[int, Episode]] = list(enumerate(episodes))
        self._groups: list[tuple[list[int], BatchCast]] = []
        self._groups_for: tuple[int, ...] | None = None
        self.casts = 0

    @property
    def running(self) -> list[int]:
        """Indices (into the episodes given) of the episodes still running."""
        return [i for i, _ in self._running]

    def _batch_casts(self) -> list[tuple[list[int], BatchCast]]:
        """Groups of running episodes (positions in the running list) that share one cast, rebuilt when one
        drops out."""
        ids = tuple(i for i, _ in self._running)
        if ids != self._groups_for:
            by_key: dict[bytes, list[int]] = {}
            for pos, (_, ep) in enumerate(self._running):
                key = ep.laser.batch_key
                if key is not None:
                    by_key.setdefault(key, []).append(pos)
            self._groups = [(g, BatchCast([self._running[p][1].laser for p in g])) for g in by_key.values()
                            if len(g) > 1]
            self._groups_for = ids
        return self._groups

    def tick(self) -> list[tuple[int, Exception | None]]:
        """One control tick of every running episode; the episodes that ended in it drop out.

        Returns:
            ``(index, None)`` for each episode that finished in this tick, ``(index, exception)`` for each
            that raised (an ``Exception``; it is out of the batch, the others go on).
        """
        ended: list[tuple[int, Exception | None]] = []
        still: list[tuple[int, Episode]] = []
        running = [(i, ep) for i, ep in self._running if not ep.finished]
        ended += [(i, None) for i, ep in self._running if ep.finished]
        self._running = running
        poses: list[Pose2D | None] = [None] * len(running)
        casts: list[np.ndarray | None] = [None] * len(running)
        for group, cast in self._batch_casts():
            try:
                group_poses = [running[p][1].world.robot_pose() for p in group]
                t0 = time.perf_counter()
                rows = cast(group_poses)
                share = (time.perf_counter() - t0) / len(group)
            except Exception:  # noqa: BLE001 - each episode then casts alone, so its own error is its own
                continue
            self.casts += 1
            for j, p in enumerate(group):
                poses[p], casts[p] = group_poses[j], rows[j]
                running[p][1].profile["scanner"] += share
        for pos, (i, ep) in enumerate(running):
            try:
                ep._tick(poses[pos], casts[pos])
            except Exception as exc:  # noqa: BLE001 - one episode raising must not lose the batch
                ended.append((i, exc))
                continue
            if ep.finished:
                ended.append((i, None))
            else:
                still.append((i, ep))
        self._running = still
        return ended

    def run(self) -> Iterator[tuple[int, Episode, EpisodeRecord | Exception]]:
        """Advance until every episode has ended; yield ``(index, episode, record or exception)`` as each ends
        (its record is made then; an exception raised by the episode or its record is yielded, not raised)."""
        episodes = dict(self._running)
        while self._running:
            for i, outcome in self.tick():
                ep = episodes.pop(i)
                yield i, ep, (outcome if outcome is not None else _record(ep))


def _record(ep: Episode) -> EpisodeRecord | Exception:
    """The episode's record with ``timing["wall_s"]`` its own time [s], or the exception making it raised."""
    t0 = time.perf_counter()
    try:
        rec = ep.record()
    except Exception as exc:  # noqa: BLE001 - e.g. a metric that fails: this episode's error only
        return exc
    rec.timing["wall_s"] = ep.setup_s + sum(ep.profile.values()) + (time.perf_counter() - t0)
    return rec


def run_episodes(requests: Sequence[Mapping[str, Any]]) -> Iterator[tuple[int, EpisodeRecord | Exception]]:
    """Run episodes in one lockstep batch; yield ``(index, record)`` as each ends, in the order they end.

    Args:
        requests: One mapping per episode of :class:`~bsc_qp.sim.episode.Episode`'s (and
            :func:`~bsc_qp.sim.runner.run_episode`'s) keyword arguments, ``scenario`` and ``controller``
            included (``profile`` is not taken: each record's ``timing`` has the episode's own wall time).

    Yields:
        ``(index into requests, EpisodeRecord)``, or ``(index, exception)`` for an episode that raised while
        it was built, ticked or recorded (the others are not affected). Each record equals the one
        ``run_episode(**request)`` gives, bit for bit, except its wall-clock ``timing``.
    """
    built: list[Episode] = []
    where: list[int] = []
    for i, req in enumerate(requests):
        try:
            built.append(Episode(**req))
        except Exception as exc:  # noqa: BLE001 - a bad request is its own error, the rest run
            yield i, exc
            continue
        where.append(i)
    for j, _, outcome in EpisodeBatch(built).run():
        yield where[j], outcome
