"""``bsc-qp run``, ``demo``, ``plot`` and ``replay``: the simulator's sub-commands.

Examples::

    bsc-qp run --scenario doorway --controller qp --delay 1.0 --drift 0.3 --out run.json --plot run.png
    bsc-qp demo --out demo_out
    bsc-qp plot run.json                     # re-plot a saved record (run.png beside it)
    bsc-qp replay run.json --out run.gif     # animate it (.mp4 where ffmpeg is installed)

Outputs are checked before any simulation runs, and errors name the path given. A user error is raised
as ``ValueError`` (or a :class:`~bsc_qp.exceptions.BscQPError`); :func:`bsc_qp.cli.main` prints it as one
``error: ...`` line and exits 2.

Start-up: building these parsers imports only the scenario loader and the name lists; the episode
machinery (and pymunk), tqdm, matplotlib and the bag writer are imported when a command needs them.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .controllers import ALPHA_LAWS, CONTROLLERS
from .disturbances import DRIFT_MODELS, Disturbance
from .files import check_output_path
from .scenarios import list_scenarios, load_scenario

if TYPE_CHECKING:
    from .frame import TickFrame
    from .record import EpisodeRecord

__all__ = ["register", "require_sim_extra", "Progress", "DEMO_LEGEND", "SIM_MODULES", "run_episode"]

#: What an episode cannot run without (pymunk: the physics; scipy: the DWA agent's navigation function);
#: :func:`require_sim_extra` checks they are installed without importing them. matplotlib and tqdm are needed only by
#: ``--plot`` and the progress bar, and a missing one is named when that runs (:func:`bsc_qp.cli.main`).
SIM_MODULES = ("pymunk", "scipy")

#: What the demo table's columns mean (printed under it).
DEMO_LEGEND = """\
columns: success = finished before the time limit; time_s, distance_m = time and path length to the finish;
  collisions / at_fault = contact onsets / those where the robot drove into the contact;
  min_clear_m = smallest gap between the footprint and any surface [m];
  mean_alpha = mean agent authority (0 = operator only, 1 = agent only);
  alpha_TV = total variation of alpha (sum of |alpha change| per tick: how often authority moved);
  op_dev = mean gap between the command the operator sent and what the controller received
           (normalised by the robot's limits; latency and the yaw bias make it > 0);
  fallbacks = ticks on which the controller braked instead of blending: for manual these are the
              first {delay:g} s ({ticks} ticks at 20 Hz), before the delayed operator's first command arrives;
  stalled_s = longest stretch in which the robot stayed within 0.1 m for 3 s windows."""


class Progress:
    """A run_episode observer that shows simulated time against the time limit on stderr (tqdm).

    Args:
        total_s: The episode's time limit [s].
        label: Text before the bar.
        enabled: None = only when stderr is a terminal; True / False force it.
    """

    def __init__(self, total_s: float, label: str, enabled: bool | None = None, file: Any = None) -> None:
        stream = file if file is not None else sys.stderr
        if enabled is None:  # tqdm's rule for disable=None, decided here so a hidden bar never imports tqdm
            try:
                enabled = bool(stream.isatty())
            except (AttributeError, ValueError):
                enabled = False
        self._bar: Any = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=round(total_s, 2), desc=label, unit="sim s", leave=False, file=stream,
                             bar_format="{desc}: {n:.1f}/{total:.0f} sim s |{bar}| {elapsed}")
        self._shown = 0.0

    def __call__(self, frame: TickFrame) -> None:
        t = frame.t + frame.dt
        if self._bar is not None and t - self._shown >= 0.5:
            self._bar.update(round(t - self._shown, 2))
            self._shown = t

    def close(self) -> None:
        """Remove the bar."""
        if self._bar is not None:
            self._bar.close()


def run_episode(*args: Any, **kwargs: Any) -> EpisodeRecord:
    """:func:`bsc_qp.sim.runner.run_episode`, imported on the first call (keeps ``--help`` fast)."""
    from .runner import run_episode as run

    return run(*args, **kwargs)


def seed_type(text: str) -> int:
    """argparse type of ``--seed``: an integer >= 0 (numpy's SeedSequence rejects negatives)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--seed must be >= 0, got {value}")
    return value


def _plot_path(text: str) -> Path:
    """argparse type of ``--plot``: a path whose suffix matplotlib can write (none = PNG)."""
    from .plotting import plot_format

    path = Path(text)
    try:
        plot_format(path)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return path


def _anim_path(text: str) -> Path:
    """argparse type of ``replay --out``: ``.gif`` (Pillow) or ``.mp4`` (ffmpeg)."""
    path = Path(text)
    if path.suffix.lower() not in (".gif", ".mp4"):
        raise argparse.ArgumentTypeError(f"{text}: the animation must end in .gif or .mp4")
    return path


def _check_outputs(*paths: Path | None) -> str | None:
    for p in paths:
        if p is not None:
            why = check_output_path(p)
            if why is not None:
                return why
    return None


def require_sim_extra() -> None:
    """Check that every module in :data:`SIM_MODULES` is installed, without importing any (start-up time).

    Raises:
        ModuleNotFoundError: One is missing (its ``name`` says which); a sub-command's ``register`` raises
            it so that :mod:`bsc_qp.cli` adds stubs that name the extra.
    """
    for name in SIM_MODULES:
        if importlib.util.find_spec(name) is None:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run``, ``demo``, ``plot`` and ``replay`` to the ``bsc-qp`` sub-commands.

    Raises:
        ModuleNotFoundError: The ``sim`` extra is missing (:func:`require_sim_extra`).
    """
    require_sim_extra()
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = sub.add_parser("run", help="run one simulated episode and print its metrics", formatter_class=fmt,
                       description="Run one simulated episode and print its metrics.")
    p.add_argument("--scenario", default="doorway",
                   help=f"built-in name ({', '.join(list_scenarios())}) or a JSON path")
    p.add_argument("--controller", default="qp", choices=CONTROLLERS, metavar="{" + ",".join(CONTROLLERS) + "}",
                   help="shared-control law")
    p.add_argument("--alpha", default=ALPHA_LAWS[0], choices=ALPHA_LAWS,
                   help="alpha law of a blending controller: enes-book (the paper's Eq. 2) or adaptive "
                        "(trust from persistent disagreement, latency-weighted, no cancellation standstill)")
    p.add_argument("--delay", type=float, default=0.0, help="fixed operator input latency [s]")
    p.add_argument("--delay-range", type=float, nargs=2, metavar=("MIN", "MAX"), default=None,
                   help="per-message uniform input latency [s] (replaces --delay)")
    p.add_argument("--jitter", type=float, default=0.0, help="extra uniform input latency [0, J] per message [s]")
    p.add_argument("--visual-delay", type=float, default=0.0, help="operator sees the world this late [s]")
    p.add_argument("--drift", type=float, default=0.0, help="paper's odometry drift [rad/s]")
    p.add_argument("--drift-model", choices=DRIFT_MODELS, default=DRIFT_MODELS[0],
                   help="how the odometry drifts: gyro-bias (dead reckoning with a biased gyro) "
                        "or frame-rotation (the odometry frame rotates about the start)")
    p.add_argument("--yaw-bias", type=float, default=0.0, help="published code's drift: operator yaw-rate bias [rad/s]")
    p.add_argument("--seed", type=seed_type, default=0, help="seed of every random stream (integer >= 0)")
    p.add_argument("--control-hz", type=float, default=20.0,
                   help="control rate [Hz]: operator, agent and controller tick at this rate")
    p.add_argument("--physics-hz", type=float, default=100.0,
                   help="physics rate [Hz]; an integer multiple of --control-hz")
    p.add_argument("--out", type=Path, default=None, help="write the episode record as JSON")
    p.add_argument("--plot", type=_plot_path, default=None, help="write a plot of the episode (PNG, PDF or SVG)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    _add_bag_option(p)
    p.set_defaults(func=_cmd_run)

    d = sub.add_parser("demo", help="doorway with 1 s delay and 0.3 rad/s drift: qp vs linear vs manual",
                       formatter_class=fmt)
    d.add_argument("--out", type=Path, default=Path("demo_out"), help="output directory")
    d.add_argument("--seed", type=seed_type, default=0, help="seed of every random stream (integer >= 0)")
    d.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    d.set_defaults(func=_cmd_demo)

    q = sub.add_parser("plot", help="re-plot a saved episode record (bsc-qp run --out)", formatter_class=fmt)
    q.add_argument("record", type=Path, help="episode record JSON")
    q.add_argument("--out", type=_plot_path, default=None, help="image file (default: the record's name, .png)")
    q.set_defaults(func=_cmd_plot)

    r = sub.add_parser("replay", help="animate a saved episode record as a GIF (or MP4 with ffmpeg)",
                       formatter_class=fmt,
                       description="Animate a saved episode: the world, people where they were, the scan (the "
                                   "episode is re-simulated from the record to get it, and checked against the "
                                   "record), the robot with its operator / agent / command arrows, and alpha.")
    r.add_argument("record", type=Path, help="episode record JSON")
    r.add_argument("--out", type=_anim_path, required=True, help="animation file: .gif or .mp4")
    r.add_argument("--fps", type=int, default=10, help="frames per second of the animation")
    r.add_argument("--speed", type=float, default=2.0, help="simulated seconds per second of animation")
    r.add_argument("--no-scan", action="store_true", help="do not re-simulate for the scan")
    r.set_defaults(func=_cmd_replay)


def _bag_path(text: str) -> Path:
    """argparse type of ``--bag``: :func:`bsc_qp.bags.cli.bag_path`, imported only when ``--bag`` is given."""
    from ..bags.cli import bag_path

    return bag_path(text)


def _add_bag_option(p: argparse.ArgumentParser) -> None:
    """``--bag FILE`` of ``run`` (the ``bag`` extra's writer, :mod:`bsc_qp.bags`)."""
    p.add_argument("--bag", type=_bag_path, default=None, help="write the episode as a ROS bag: FILE.mcap (ROS 2, "
                   "MCAP) or FILE.bag (ROS 1); needs the 'bag' extra")


def _disturbance(args: argparse.Namespace) -> Disturbance:
    return Disturbance(
        delay_s=args.delay,
        delay_range_s=tuple(args.delay_range) if args.delay_range else None,
        jitter_s=args.jitter,
        visual_delay_s=args.visual_delay,
        drift_rad_per_s=args.drift,
        drift_model=args.drift_model,
        yaw_bias_rad_per_s=args.yaw_bias,
    )


def _format_metrics(rec: Any) -> str:
    lines = []
    for key, val in rec.metrics.items():
        lines.append(f"  {key:27s} {val}" if isinstance(val, (bool, int)) else f"  {key:27s} {val:.4g}")
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    why = _check_outputs(args.out, args.plot, args.bag)
    if why is not None:
        raise ValueError(why)
    dist = _disturbance(args)
    scen = load_scenario(args.scenario)
    spec = args.controller if args.alpha == ALPHA_LAWS[0] else f"{args.controller}:{args.alpha}"
    bag: Any = contextlib.nullcontext([])
    if args.bag is not None:
        from ..bags.cli import episode_bag

        bag = episode_bag(args.bag, args.scenario, spec)
    progress = Progress(scen.time_limit_s, f"{scen.name} {spec}", False if args.no_progress else None)
    try:
        with bag as observers:
            rec = run_episode(scen, spec, disturbance=dist, seed=args.seed, control_hz=args.control_hz,
                              physics_hz=args.physics_hz, observers=[*observers, progress])
    finally:
        progress.close()
    print(f"scenario {rec.scenario}  controller {rec.controller}  seed {rec.seed}")
    print(f"delay {dist.delay_s:g} s  delay range {dist.delay_range_s}  jitter {dist.jitter_s:g} s  "
          f"visual delay {dist.visual_delay_s:g} s  drift {dist.drift_rad_per_s:g} rad/s ({dist.drift_model})  "
          f"yaw bias {dist.yaw_bias_rad_per_s:g} rad/s")
    print(_format_metrics(rec))
    if args.out is not None:
        rec.to_json(args.out)
        print(f"record written to {args.out}")
    if args.plot is not None:
        from .plotting import plot_episode

        print(f"plot written to {plot_episode(rec, args.plot)}")
    if args.bag is not None:
        print(f"bag written to {args.bag}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .metrics import METRIC_NAMES
    from .plotting import plot_episode, plot_overlay

    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} is a file; --out names a folder")
    out.mkdir(parents=True, exist_ok=True)
    why = check_output_path(out / "doorway_qp.png")
    if why is not None:
        raise ValueError(why)
    dist = Disturbance(delay_s=1.0, drift_rad_per_s=0.3)
    scen = load_scenario("doorway")
    records = []
    controllers = ("qp", "linear", "manual")
    for i, ctrl in enumerate(controllers):
        progress = Progress(scen.time_limit_s, f"[{i + 1}/{len(controllers)}] doorway {ctrl}",
                            False if args.no_progress else None)
        try:
            rec = run_episode("doorway", ctrl, disturbance=dist, seed=args.seed, observers=[progress])
        finally:
            progress.close()
        plot_episode(rec, out / f"doorway_{ctrl}.png")
        records.append(rec)
    plot_overlay(records, out / "doorway_overlay.png", title="doorway, 1 s input delay, 0.3 rad/s odometry drift")
    short = {"robot_at_fault_collisions": "at_fault", "alpha_total_variation": "alpha_TV",
             "operator_deviation": "op_dev", "min_clearance_m": "min_clear_m", "fallback_count": "fallbacks"}
    print("doorway, delay 1.0 s, drift 0.3 rad/s, seed", args.seed)
    print(f"{'controller':10s} " + " ".join(f"{short.get(k, k):>11s}" for k in METRIC_NAMES))
    for rec in records:
        cells = [f"{str(v):>11s}" if isinstance(v, (bool, int)) else f"{v:11.3f}"
                 for v in (rec.metrics[k] for k in METRIC_NAMES)]
        print(f"{rec.controller:10s} " + " ".join(cells))
    print(DEMO_LEGEND.format(delay=dist.delay_s, ticks=round(dist.delay_s * 20)))
    print(f"plots written to {out}/ (one per controller, and doorway_overlay.png)")
    return 0


def _load_record(path: Path) -> Any:
    from .record import EpisodeRecord

    try:
        return EpisodeRecord.from_json(path)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not an episode record (not valid JSON: {exc})") from None
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"{path}: not an episode record (bsc-qp run --out writes one): {exc!r}") from None


def _cmd_plot(args: argparse.Namespace) -> int:
    out = args.out if args.out is not None else args.record.with_suffix(".png")
    why = _check_outputs(out)
    if why is not None:
        raise ValueError(why)
    rec = _load_record(args.record)
    from .plotting import plot_episode

    print(f"plot written to {plot_episode(rec, out)}")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    for name in ("fps", "speed"):
        v = getattr(args, name)
        if not (v > 0 and v < 1e3):
            raise ValueError(f"--{name} must be a number in (0, 1000), got {v}")
    why = _check_outputs(args.out)
    if why is not None:
        raise ValueError(why)
    rec = _load_record(args.record)
    from .replay import animate_record

    result = animate_record(rec, args.out, fps=args.fps, speed=args.speed, scan=not args.no_scan,
                            progress=sys.stderr.isatty())
    print(f"{result.frames} frames ({result.note}) written to {args.out}")
    return 0
