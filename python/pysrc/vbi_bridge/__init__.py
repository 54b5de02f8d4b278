"""vbi_bridge — vehicle–bridge interaction co-simulation from Python.

The Python face of vbi (a Rust co-simulator: the vehicle and the bridge are
separate slaves coupled every time step, by default as two processes over
shared memory). Every function does what the matching ``vbi`` command does,
through the same library, so results are bit-identical to the CLI's::

    import vbi_bridge as vbi

    r = vbi.run("scenarios/quickstart.toml", set={"run.speed": 20.0})
    r.summary["impact_factor"]          # dict, as `vbi run --json`
    r.history["deflection_m"]           # history.csv by column name

``history`` is a pandas DataFrame when pandas is installed, else a NumPy
structured array. Errors raise :class:`ScenarioError` (with ``file``,
``key``, ``allowed``) and the other classes of :mod:`vbi_bridge.errors`.
The slave processes of the shm transport ship inside this package
(``vbi_bridge/bin``).
"""

from __future__ import annotations

import json
import os
import stat
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native, road
from ._tables import frame, read_csv
from .errors import RoadError, RunError, RunFailed, ScenarioError, SweepError, VbiError

__all__ = [
    "run",
    "Run",
    "modes",
    "vehicle_info",
    "sweep",
    "Sweep",
    "merge",
    "report",
    "code",
    "road",
    "slave_binaries",
    "VbiError",
    "ScenarioError",
    "RunError",
    "RunFailed",
    "SweepError",
    "RoadError",
]

__version__ = _native.version()

PathLike = Union[str, "os.PathLike[str]"]


def slave_binaries() -> Tuple[Path, Path]:
    """The ``vehicle-proc`` and ``bridge-proc`` executables the shm
    transport starts: those shipped in this package, unless
    ``VBI_VEHICLE_PROC`` / ``VBI_BRIDGE_PROC`` name others."""
    here = Path(__file__).resolve().parent / "bin"
    out = []
    for name, env in (("vehicle-proc", "VBI_VEHICLE_PROC"), ("bridge-proc", "VBI_BRIDGE_PROC")):
        p = Path(os.environ[env]) if env in os.environ else here / name
        if p.exists() and not os.access(p, os.X_OK):
            try:  # a wheel unpacked without its permission bits
                p.chmod(p.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
            except OSError:
                pass
        out.append(p)
    return out[0], out[1]


def _toml(v: Any) -> str:
    """A Python value as TOML text for a ``--set key=value`` override."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if f != f or f in (float("inf"), float("-inf")):
            raise ValueError(f"{v!r} is not a finite number")
        return repr(f)  # shortest text that reads back to the same bits
    if isinstance(v, str):
        return json.dumps(v)  # a basic TOML string
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as a scenario value")


def _overrides(set: Optional[Union[Mapping[str, Any], Sequence[str]]]) -> List[str]:
    if set is None:
        return []
    if isinstance(set, Mapping):
        return [f"{k}={_toml(v)}" for k, v in set.items()]
    return [str(s) for s in set]


class Run:
    """A finished crossing.

    ``summary``: summary.json as a dict (what ``vbi run --json`` prints);
    ``history``: history.csv (DataFrame with pandas, else a structured
    array), columns by the history.csv names (units in the names:
    ``deflection_m``, ``moment_Nm``, ``contact_force_N`` …; deflection
    positive downward); ``out``: the directory with both files.
    """

    def __init__(self, summary: dict, history, out: Path, failure: Optional[str]):
        self.summary = summary
        self.history = history
        self.out = out
        self.failure = failure

    @property
    def impact_factor(self) -> float:
        """IM by deflection at the response point: max dynamic / max static − 1."""
        return self.summary["impact_factor"]

    def column(self, name: str) -> np.ndarray:
        """One history column as a float array."""
        return np.asarray(self.history[name], dtype=np.float64)

    def report(self, out: Optional[PathLike] = None) -> Path:
        """Writes the HTML report of this run (``vbi report``); its path."""
        return report(self.out, out)

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"<vbi Run {s.get('scenario_file')}: IM {s.get('impact_factor'):.4f}, "
            f"{s.get('steps')} steps, status {s.get('status')!r}, out {str(self.out)!r}>"
        )


def run(
    scenario: PathLike,
    set: Optional[Union[Mapping[str, Any], Sequence[str]]] = None,
    transport: str = "shm",
    out: Optional[PathLike] = None,
    *,
    monolithic: bool = False,
    diagnostics: bool = False,
    reply_timeout: float = 1.0,
    pandas: Optional[bool] = None,
) -> Run:
    """Runs one coupled crossing of ``scenario`` (a TOML file), as
    ``vbi run SCENARIO [--set k=v …] --transport T --out OUT --json``.

    ``set``: overrides, ``{"run.speed": 20.0, "road.class": "C"}`` (or
    ``["run.speed=20.0"]``), checked like the file. ``transport``:
    ``"shm"`` (vehicle and bridge as two processes over shared memory, the
    default) or ``"inproc"``; results are bit-identical. ``out``: where
    summary.json and history.csv go (default: a new temporary directory).
    ``pandas``: force (True) or avoid (False) a DataFrame.
    Raises :class:`ScenarioError` for a bad scenario, :class:`RunFailed`
    (with the partial result) if the run stopped early.
    """
    if out is None:
        out = tempfile.mkdtemp(prefix="vbi-run-")
    vp, bp = (None, None)
    if transport == "shm" and not monolithic:
        v, b = slave_binaries()
        vp, bp = str(v), str(b)
    summary, header, cols, out_dir, failure = _native.run(
        os.fspath(scenario),
        _overrides(set),
        transport,
        os.fspath(out),
        vp,
        bp,
        monolithic,
        diagnostics,
        float(reply_timeout),
    )
    columns = [np.frombuffer(c, dtype="<f8").copy() for c in cols]
    result = Run(json.loads(summary), frame(header, columns, pandas), Path(out_dir), failure)
    if failure is not None:
        raise RunFailed(f"{failure} (partial results written to {out_dir})", result)
    return result


def modes(
    scenario: PathLike,
    set=None,
    *,
    export: Optional[PathLike] = None,
    plot: Optional[PathLike] = None,
    count: int = 6,
) -> dict:
    """The bridge's natural frequencies (Hz) and mode types, as
    ``vbi modes --json``; ``export`` writes the modal model (.json/.csv),
    ``plot`` the first ``count`` mode shapes (SVG + PNG)."""
    return json.loads(
        _native.modes(
            os.fspath(scenario),
            _overrides(set),
            None if export is None else os.fspath(export),
            None if plot is None else os.fspath(plot),
            int(count),
        )
    )


def vehicle_info(scenario: PathLike, set=None) -> dict:
    """The vehicle's DOFs, total mass (kg), static axle loads (N) and modes,
    as ``vbi vehicle info --json``."""
    return json.loads(_native.vehicle_info(os.fspath(scenario), _overrides(set)))


def code(frequency_hz: float, span_m: float, axles: int = 3) -> dict:
    """Design-code impact factors (JTG D60-2015, AASHTO LRFD / Standard,
    CSA S6) for a first bending frequency and span, as ``vbi code --json``."""
    return json.loads(_native.code(float(frequency_hz), float(span_m), int(axles)))


class Sweep:
    """A sweep's outcome: ``summary`` (jobs, skipped, ran, failed,
    wall_time_s), ``results`` (results.csv: DataFrame or structured array),
    ``points`` (points.csv, one row per run and named output point; None
    for a sweep without points), ``stats`` (stats.json) and ``out``."""

    def __init__(self, summary: dict, out: Path, pandas: Optional[bool]):
        self.summary = summary
        self.out = out
        self.results = read_csv(out / "results.csv", pandas)
        points = out / "points.csv"
        has_points = points.exists() and len(points.read_text().splitlines()) > 1
        self.points = read_csv(points, pandas) if has_points else None
        stats = out / "stats.json"
        self.stats = json.loads(stats.read_text()) if stats.exists() else {}

    def report(self, out: Optional[PathLike] = None) -> Path:
        """Writes the HTML report of the sweep; its path."""
        return report(self.out, out)

    def __repr__(self) -> str:
        return f"<vbi Sweep {str(self.out)!r}: {self.summary}>"


def _rows_done(results: Path) -> int:
    try:
        with open(results, "rb") as f:
            return max(sum(1 for line in f if line.endswith(b"\n")) - 1, 0)
    except OSError:
        return 0


class _Bar:
    """tqdm (the notebook widget where available) or plain text lines."""

    def __init__(self, total: int, initial: int, enabled: bool):
        self.bar = None
        self.enabled = enabled and total > 0
        self.total = total
        self.last = -1
        if not self.enabled:
            return
        try:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="run", desc="vbi sweep")
        except ImportError:
            self.bar = None

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.n = done
            self.bar.refresh()
        elif done != self.last and (done == self.total or done - max(self.last, 0) >= max(self.total // 20, 1)):
            print(f"vbi sweep: {done}/{self.total} runs", flush=True)
            self.last = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def sweep(
    study: PathLike,
    out: PathLike,
    *,
    jobs: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
    limit: Optional[int] = None,
    progress: bool = True,
    pandas: Optional[bool] = None,
    batch: Optional[int] = None,
    batch_memory_mb: Optional[int] = None,
) -> Sweep:
    """Runs (or resumes) a sweep, as ``vbi sweep STUDY --out OUT``: runs
    in parallel (``jobs``, default the CPUs), each finished run appended to
    results.csv at once (a re-run skips what is there), ``shard=(i, n)``
    runs share i of n. ``progress``: a bar (tqdm's notebook widget when tqdm
    is installed, else a line per 5 %). ``batch`` and ``batch_memory_mb``
    are ``--batch`` (runs per batch over shm, 1–64, default 64) and
    ``--batch-memory-mb`` (the memory the batches' step records may take,
    default half of what the process may still take); the results do not
    depend on them, ``summary["batch"]`` tells the batch used. An interrupt
    (Ctrl-C, a notebook's stop) stops it: no new runs, those in flight
    finish and are recorded, then ``KeyboardInterrupt`` is raised; the same
    call resumes it."""
    study, out_p = os.fspath(study), Path(out)
    jobs = jobs or os.cpu_count() or 1
    total = _native.sweep_size(study, shard)
    results = out_p / "results.csv"
    done_before = _rows_done(results)
    outcome: Dict[str, Any] = {}
    # The wheel's slave processes, for the runs over shared memory (the
    # sweep file's transport; the default is shm).
    vp, bp = (str(p) for p in slave_binaries())

    stop = _native.SweepStop()
    # Its own end, not Thread.join: a join that KeyboardInterrupt broke
    # returns at once afterwards (and is_alive says False) on CPython ≤ 3.12.
    done = threading.Event()

    def work() -> None:
        try:
            outcome["summary"] = _native.sweep_run(
                study, os.fspath(out_p), int(jobs), shard, limit, vp, bp, batch, batch_memory_mb, stop
            )
        except BaseException as e:  # re-raised in the caller's thread
            outcome["error"] = e
        finally:
            done.set()

    bar = _Bar(total, min(done_before, total), progress)
    t = threading.Thread(target=work, name="vbi-sweep", daemon=True)
    t.start()
    try:
        while not done.wait(0.25):
            bar.update(min(_rows_done(results), total))
        bar.update(min(_rows_done(results), total))
    except KeyboardInterrupt:
        # Not left running behind the caller's back (it would go on writing
        # results.csv, beside any sweep started next into the same place):
        # no new runs; those in flight finish and are recorded, so the same
        # call resumes. A second interrupt leaves them.
        stop.stop()
        print(
            "vbi: stopping the sweep: the runs in flight finish and are kept in "
            f"{results} (interrupt again to leave them running)",
            file=sys.stderr,
        )
        while not done.wait(0.25):
            pass
        raise
    finally:
        bar.close()
    if "error" in outcome:
        raise outcome["error"]
    return Sweep(json.loads(outcome["summary"]), out_p, pandas)


def merge(dirs: Sequence[PathLike], out: PathLike, *, pandas: Optional[bool] = None) -> Sweep:
    """Joins shard directories into ``out`` (``vbi sweep merge``)."""
    n = _native.sweep_merge([os.fspath(d) for d in dirs], os.fspath(out))
    return Sweep({"merged": n}, Path(out), pandas)


def report(dir: PathLike, out: Optional[PathLike] = None) -> Path:
    """Writes the self-contained report.html of a run or sweep directory
    (``vbi report DIR``); its path."""
    return Path(_native.report(os.fspath(dir), None if out is None else os.fspath(out)))
