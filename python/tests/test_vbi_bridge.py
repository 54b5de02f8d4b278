"""vbi_bridge against the `vbi` CLI: the same library behind both, so every
number must be the same bits; errors carry file, key and allowed range."""

import csv
import json
import os
import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import vbi_bridge as vbi
from vbi_bridge._tables import columns_of

QUICK = "scenarios/quickstart.toml"
ROUGH = "scenarios/quickstart-rough.toml"


def history_by_name(path: Path):
    """history.csv as name → float64 array (empty fields NaN), by header."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    return head, {h: np.array([float(r[k]) if r[k] else np.nan for r in body]) for k, h in enumerate(head)}


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.ascontiguousarray(a, dtype="<f8"), np.ascontiguousarray(b, dtype="<f8")
    return a.shape == b.shape and bool(np.all(a.view("<u8") == b.view("<u8")))


def without_wall_time(summary: dict) -> dict:
    s = dict(summary)
    s.pop("wall_time_s")
    return s


def assert_run_equals_cli(r, cli, tmp_path, scenario, overrides, transport):
    cli_out = tmp_path / "cli"
    args = ["run", scenario, "--out", cli_out, "--transport", transport, "--json"]
    for o in overrides:
        args += ["--set", o]
    want = cli(*args)
    assert without_wall_time(r.summary) == without_wall_time(want)
    head, cols = history_by_name(cli_out / "history.csv")
    mine = columns_of(r.history)
    assert list(mine) == head
    for name in head:
        assert same_bits(mine[name], cols[name]), name


@pytest.mark.parametrize("transport", ["shm", "inproc"])
def test_run_equals_cli_bit_for_bit(cli, repo, tmp_path, transport):
    os.chdir(repo)
    r = vbi.run(ROUGH, set={"run.speed_kmh": 72, "road.class": "C"}, transport=transport, out=tmp_path / "py")
    assert r.summary["transport"] == transport and r.summary["status"] == "ok"
    assert r.summary["steps"] == len(r.history) - 1
    assert_run_equals_cli(r, cli, tmp_path, ROUGH, ["run.speed_kmh=72", "road.class=\"C\""], transport)
    # The files in `out` are the CLI's files.
    assert (tmp_path / "py" / "history.csv").read_text() == (tmp_path / "cli" / "history.csv").read_text()


def test_shm_from_python_uses_the_shipped_slaves_and_equals_inproc(repo, tmp_path):
    os.chdir(repo)
    v, b = vbi.slave_binaries()
    assert v.is_file() and os.access(v, os.X_OK), v
    assert b.is_file() and os.access(b, os.X_OK), b
    shm = vbi.run(QUICK, transport="shm", out=tmp_path / "shm", pandas=False)
    inp = vbi.run(QUICK, transport="inproc", out=tmp_path / "inproc", pandas=False)
    assert shm.history.dtype.names == inp.history.dtype.names
    for n in shm.history.dtype.names:
        assert same_bits(shm.history[n], inp.history[n]), n
    assert shm.impact_factor == inp.impact_factor


def test_history_is_a_structured_array_without_pandas_and_a_frame_with_it(repo, tmp_path):
    os.chdir(repo)
    r = vbi.run(QUICK, transport="inproc", out=tmp_path / "a", pandas=False)
    assert isinstance(r.history, np.ndarray) and r.history.dtype.names[:3] == ("t", "vehicle_x", "deflection_m")
    # Static deflection peaks where the summary says (positive downward).
    assert np.nanmax(r.history["static_deflection_m"]) == r.summary["max_static_deflection_m"]
    assert np.nanmax(r.history["deflection_m"]) == r.summary["max_dynamic_deflection_m"]
    pd = pytest.importorskip("pandas")
    f = vbi.run(QUICK, transport="inproc", out=tmp_path / "b", pandas=True).history
    assert isinstance(f, pd.DataFrame) and list(f.columns) == list(r.history.dtype.names)


def test_scenario_errors_carry_file_key_and_allowed_range(repo):
    os.chdir(repo)
    with pytest.raises(vbi.ScenarioError) as e:
        vbi.run(QUICK, set={"vehicle.sprung_mass": -3.0}, transport="inproc")
    err = e.value
    assert err.file.endswith("quickstart.toml")
    assert err.key == "vehicle.sprung_mass"
    assert err.value == "-3"
    assert "> 0" in err.allowed and "kg" in err.allowed
    assert err.errors[0] == {"key": err.key, "value": err.value, "allowed": err.allowed}
    with pytest.raises(vbi.ScenarioError) as e:
        vbi.run(QUICK, set={"run.time_step": 5.0}, transport="inproc")
    assert e.value.key == "run.time_step" and "0.1" in e.value.allowed
    with pytest.raises(vbi.ScenarioError) as e:
        vbi.modes(QUICK, set={"bridge.sppans": [30.0]})
    assert "sppans" in str(e.value) and e.value.file.endswith("quickstart.toml")
    with pytest.raises(vbi.ScenarioError) as e:
        vbi.run("scenarios/no-such-file.toml")
    assert e.value.file.endswith("no-such-file.toml")


def test_modes_and_vehicle_info_equal_the_cli(cli, repo):
    os.chdir(repo)
    assert vbi.modes("scenarios/t-beam-25m.toml") == cli("modes", "scenarios/t-beam-25m.toml", "--json")
    assert vbi.modes(QUICK, set={"bridge.damping_ratio": 0.03}) == cli(
        "modes", QUICK, "--set", "bridge.damping_ratio=0.03", "--json"
    )
    assert vbi.vehicle_info("scenarios/box-girder-40m.toml") == cli(
        "vehicle", "info", "scenarios/box-girder-40m.toml", "--json"
    )


def test_road_generate_and_classify_equal_the_cli(cli, tmp_path):
    f = tmp_path / "cli.csv"
    g = cli("road", "generate", "--class", "C", "--length", "300", "--dx", "0.05", "--seed", "7",
            "--tracks", "2", "--out", f, "--json")
    p = vbi.road.generate("C", length=300, dx=0.05, seed=7, tracks=2, out=tmp_path / "py.csv")
    assert (tmp_path / "py.csv").read_text() == f.read_text()
    assert (p.gd_n0, p.n0, p.rms_m) == (g["gd_n0"], g["n0"], g["rms_m"])
    assert len(p.x) == g["points"] and p.right is not None
    c = vbi.road.classify(p, plot=tmp_path / "psd.svg")
    assert c == cli("road", "classify", f, "--json")
    assert c["class"] == "C"
    assert (tmp_path / "psd.svg").exists() and (tmp_path / "psd.png").read_bytes()[1:4] == b"PNG"
    with pytest.raises(vbi.RoadError):
        vbi.road.generate("Z")


def test_code_equals_the_cli(cli):
    assert vbi.code(3.1, 40.0, 3) == cli("code", "--frequency", "3.1", "--span", "40", "--axles", "3", "--json")


def sweep_rows(path: Path):
    """results.csv rows without the wall-time column, sorted by key."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall_time_s")
    return sorted(tuple(v for k, v in enumerate(r) if k != wall) for r in rows[1:])


def test_sweep_equals_the_cli_and_resumes(cli, repo, tmp_path):
    os.chdir(repo)
    study = "scenarios/sweep-quickstart.toml"
    cli("sweep", study, "--out", tmp_path / "cli", "--jobs", "2", json_out=False)
    part = vbi.sweep(study, tmp_path / "py", jobs=2, limit=3, progress=False)
    assert part.summary["ran"] == 3
    s = vbi.sweep(study, tmp_path / "py", jobs=2, progress=True)
    assert (s.summary["skipped"], s.summary["ran"], s.summary["failed"]) == (3, 5, 0)
    assert sweep_rows(tmp_path / "py" / "results.csv") == sweep_rows(tmp_path / "cli" / "results.csv")
    assert len(columns_of(s.results)["impact_factor"]) == 8
    assert s.stats["runs"] == 8
    html = s.report()
    assert html.exists() and "fig-histogram" in html.read_text()


def test_a_sweeps_batch_is_lowered_to_its_memory_and_its_rows_stay(cli, repo, tmp_path):
    """``batch_memory_mb`` lowers the batch (1 MB holds no run's records) as
    ``--batch-memory-mb`` does; the rows are the CLI's; a batch out of range
    is refused by name."""
    os.chdir(repo)
    study = "scenarios/sweep-quickstart.toml"
    cli("sweep", study, "--out", tmp_path / "cli", "--jobs", "1", json_out=False)
    s = vbi.sweep(study, tmp_path / "py", jobs=1, batch=8, batch_memory_mb=1, progress=False)
    assert (s.summary["batch"], s.summary["ran"], s.summary["failed"]) == (1, 8, 0)
    assert sweep_rows(tmp_path / "py" / "results.csv") == sweep_rows(tmp_path / "cli" / "results.csv")
    big = vbi.sweep(study, tmp_path / "big", jobs=1, batch=8, progress=False)
    assert big.summary["batch"] == 8
    with pytest.raises(vbi.VbiError, match="batch = 65"):
        vbi.sweep(study, tmp_path / "bad", jobs=1, batch=65, progress=False)


def test_an_interrupted_sweep_stops_keeps_whole_rows_and_resumes(cli, repo, tmp_path):
    """KeyboardInterrupt during ``sweep`` (a notebook's stop) stops the
    sweep: no thread is left running it, results.csv holds whole rows of
    fewer than all runs, and the same call resumes to the CLI's result."""
    import _thread

    os.chdir(repo)
    study = tmp_path / "study.toml"
    base = repo / "scenarios" / "quickstart-rough.toml"
    study.write_text(
        f'base = "{base}"\nsamples = 3\nseed = 4\nset = ["run.free_vibration=4"]\n\n'
        '[[axis]]\nkey = "run.speed_kmh"\nvalues = [60, 90, 120, 150]\n'
    )
    out = tmp_path / "py"
    threading.Timer(1.0, _thread.interrupt_main).start()
    with pytest.raises(KeyboardInterrupt):
        vbi.sweep(study, out, jobs=1, batch=1, progress=False)
    # (By name: Thread.is_alive can be wrong after an interrupted join.)
    time.sleep(0.1)
    assert "vbi-sweep" not in [t.name for t in threading.enumerate()]
    lines = (out / "results.csv").read_text().splitlines()
    fields = len(lines[0].split(","))
    assert 1 <= len(lines) - 1 < 12, lines
    assert all(len(l.split(",")) == fields for l in lines)
    time.sleep(0.5)
    assert len((out / "results.csv").read_text().splitlines()) == len(lines), "still running"
    s = vbi.sweep(study, out, jobs=1, progress=False)
    assert (s.summary["skipped"], s.summary["ran"], s.summary["stopped"]) == (len(lines) - 1, 12 - len(lines) + 1, False)
    cli("sweep", study, "--out", tmp_path / "cli", "--jobs", "1", json_out=False)
    assert sweep_rows(out / "results.csv") == sweep_rows(tmp_path / "cli" / "results.csv")


def test_readme_example_runs_and_equals_the_cli(cli, repo, tmp_path):
    """The notebook-style example of docs/python.md (the README's), run as
    written; its numbers are `vbi run --json`'s."""
    os.chdir(repo)
    text = (repo / "docs" / "python.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    ns: dict = {}
    exec(compile(code, "docs/python.md", "exec"), ns)
    r = ns["r"]
    want = cli("run", QUICK, "--set", "run.speed=20.0", "--out", tmp_path / "cli", "--json")
    assert without_wall_time(r.summary) == without_wall_time(want)
    assert ns["im"] == want["impact_factor"]
