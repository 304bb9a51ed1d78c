"""The command line end to end: files written, readable by fmpy, errors named, nothing half-written."""
import json
import subprocess
import sys

import pytest
from fmpy.util import read_csv

from vehicle_track_fmu.cli import main


def test_run_writes_csv_plots_summary(tmp_path):
    out = tmp_path / "run"
    rc = main(["run", "smooth", "--set", "distance_m=2", "--set", "speed_kmh=250", "--out", str(out), "--no-progress"])
    assert rc == 0
    r = read_csv(str(out / "results.csv"))
    assert r.dtype.names[0] == "time" and "ws1.L.Q" in r.dtype.names and "rail.L.az_ws1" in r.dtype.names
    assert r["time"][-1] == pytest.approx(2 / (250 / 3.6), abs=1e-3)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["meta"]["speed_kmh"] == 250 and summary["outputs"]["ws1.L.Q"]["max"] > 5e4
    for png in ("forces.png", "accelerations.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_override_names_key_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "bad"
    rc = main(["run", "smooth", "--set", "track.margin=5", "--out", str(out)])
    assert rc == 2
    assert "'track' is not a table" in capsys.readouterr().err
    rc = main(["run", "smooth", "--set", "speed_kmh=-1", "--out", str(out)])
    assert rc == 2 and "speed_kmh" in capsys.readouterr().err
    assert not out.exists()


def test_python_dash_m_and_presets():
    p = subprocess.run([sys.executable, "-m", "vehicle_track_fmu", "presets"], capture_output=True, text=True)
    assert p.returncode == 0 and "crh" in p.stdout and "default" in p.stdout and "MBench_S1002_v3.prw" in p.stdout
    p = subprocess.run([sys.executable, "-m", "vehicle_track_fmu", "outputs"], capture_output=True, text=True)
    assert "ws1.L.Q" in p.stdout and "[N]" in p.stdout
