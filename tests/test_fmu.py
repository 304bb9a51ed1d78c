"""The FMI 2.0 FMU: validation, equality with the package, state, bad input — each FMU session in a
subprocess (tests/fmu_driver.py), so that a crash of the FMU or of the interpreter is a test failure."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from isolated import call, cli

DRIVER = Path(__file__).with_name("fmu_driver.py")
C_LAYER = __import__("shutil").which("cc") is not None     # the build puts fmu_src/fmi2_shim.c in front


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    from vehicle_track_fmu.fmi.build import build_fmu
    return build_fmu(tmp_path_factory.mktemp("dist"))


def drive(case, fmu_path):
    p = subprocess.run([sys.executable, str(DRIVER), case, str(fmu_path)], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, f"{case}: exit {p.returncode}\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_fmpy_validate_reports_no_problems(fmu):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmu)) == []


def test_fmutool_check_passes(fmu):
    import shutil
    exe = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    p = subprocess.run([exe, "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=300)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    assert "compliant with FMI-2.0" in out and "No semantic error" in out


def test_model_description_has_units_and_initial_unknowns(fmu):
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["ws1.L.Q"].unit == "N" and by_name["carbody.az"].unit == "m/s2"
    assert by_name["ws1.L.irr_z"].causality == "input" and by_name["ws1.L.irr_z"].unit == "m"
    assert by_name["speed_kmh"].causality == "parameter"
    assert len(md.initialUnknowns) == len(md.outputs) > 100
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.canInterpolateInputs


def test_the_first_instance_on_a_machine_loads_the_kernels_the_fmu_carries(fmu, tmp_path):
    """The build ships the kernels numba compiled on this machine for the FMU's bundle (resources/vtf_bundle/
    **/__pycache__, keyed by the sources' contents): an FMU unpacked where no copy of its bundle exists yet (a
    fresh per-user cache folder, as on a colleague's machine with the same CPU and numba) and no
    vehicle_track_fmu is installed (made unimportable here) compiles nothing — without them its first
    instance compiled ~50 kernels for about a minute here. (Kernels compiled in the installed package instead
    loaded only where it was importable: their code refers to the kernels it calls by module name.)"""
    import zipfile
    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
    assert any(n.startswith("resources/vtf_bundle/physics/__pycache__/constraint_coupling._run_step-")
               and n.endswith(".nbi") for n in names)
    assert any(n.startswith("resources/vtf_bundle/__pycache__/simulator._output_vector-") for n in names)
    script = ("import sys; sys.modules['vehicle_track_fmu'] = None; from fmpy import simulate_fmu; "
              "r = simulate_fmu(sys.argv[1], stop_time=0.02, output_interval=0.002, output=['ws1.L.Q']); "
              "print('Q', float(r['ws1.L.Q'][-1]), flush=True); import os; os._exit(0)")   # a master's exit (FMI.md)
    env = dict(__import__("os").environ, VTF_CACHE_DIR=str(tmp_path / "fresh-user-cache"), NUMBA_DEBUG_CACHE="1")
    p = subprocess.run([sys.executable, "-c", script, str(fmu)], capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    loaded = p.stdout.count("[cache] data loaded from")
    compiled = [line for line in p.stdout.splitlines() if line.startswith("[cache] data saved to")]
    assert loaded >= 15 and compiled == [], compiled[:3]
    assert float(p.stdout.split("Q ")[-1]) > 5e4


def test_fmu_equals_direct_package_run_with_variable_steps(fmu):
    r = drive("equal_direct", fmu)
    assert r["max_rel"] <= 1e-9


def test_fmpy_simulate_equals_direct_run(fmu):
    from vehicle_track_fmu import load_scenario, simulate
    res = call("fmpy:simulate_fmu", str(fmu), stop_time=0.03, output_interval=1e-3, step_size=1e-3)
    ref = simulate(load_scenario("default", ["distance_m=200"]), stop_time=0.03)   # outputs every 2 ms
    rows = np.isin(np.round(res["time"], 9), np.round(ref["time"], 9))
    assert rows.sum() == ref.size
    for name in ("ws1.L.Q", "ws4.R.Y", "ws2.H", "carbody.az", "rail.L.az_ws1"):
        assert np.allclose(res[name][rows], ref[name], rtol=1e-9, atol=0.0), name


def test_rollback_and_serialized_state_are_exact(fmu):
    r = drive("rollback", fmu)
    assert r["rollback_equal"] and r["serialized_equal"]


def test_nan_input_rejected_naming_the_variable_and_instance_usable_after_restore(fmu):
    r = drive("nan_input", fmu)
    assert "discard" in r["status"]               # pythonfmu's only non-fatal doStep status
    assert any("ws3.R.irr_z" in m and "not finite" in m for m in r["messages"])
    assert r["usable"]


def test_out_of_range_parameter_fails_initialization_naming_it(fmu):
    """The failure is logged at error level naming the parameter and exitInitializationMode returns
    fmi2Error (the C layer, fmu_src/fmi2_shim.c: pythonfmu's wrapper alone cannot); the instance stays
    uninitialised — doStep is refused (discard) with the reason — and terminate and free work, no crash."""
    r = drive("bad_param", fmu)
    assert any("exitInitializationMode failed" in m and "parameter 'speed_kmh'" in m and ">= 0" in m
               for m in r["messages"])
    if C_LAYER:                                  # the C layer reports what the slave logged: fmi2Error
        assert "status 3 (error)" in r["status"]["init"]
    assert "discard" in r["status"]["step"]
    assert any("doStep refused" in m and "speed_kmh" in m for m in r["messages"])
    assert r["status"]["terminate"] == "ok" and r["status"]["free"] == "ok"


def test_missing_scenario_file_fails_naming_the_path(fmu):
    r = drive("missing_scenario", fmu)
    assert "discard" in r["status"]["step"] and r["status"]["free"] == "ok"
    assert any("/nonexistent/where/my_scenario.toml" in m for m in r["messages"])


def test_zero_and_negative_communication_steps_rejected(fmu):
    r = drive("bad_step", fmu)
    assert all("discard" in v for v in r["status"].values())
    assert sum("step size must be > 0" in m for m in r["messages"]) == 2


def test_reset_returns_to_the_initial_state(fmu):
    assert drive("reset", fmu)["same"]


def test_several_instances_differ_and_two_cosimulations_exit_cleanly(fmu):
    r = drive("multi", fmu)
    a, b = np.array(r["round0"]), np.array(r["round1"])
    assert np.array_equal(a, b)                              # the same again in a second round
    assert len({tuple(row) for row in a.tolist()}) == 3      # different parameters, different results


def test_the_fmu_runs_again_in_the_same_process(fmu):
    """fmpy unpacks the FMU afresh per simulation and deletes the folder after: a second run in the
    same process must not reuse the first run's (deleted) copy of the package and its data (both runs
    in one fresh process)."""
    a, b = call("test_fmu:_simulate_twice", str(fmu))
    assert np.array_equal(a["ws1.L.Q"], b["ws1.L.Q"])


def _simulate_twice(path):
    import fmpy
    return [fmpy.simulate_fmu(path, stop_time=0.003, output_interval=1e-3, step_size=1e-3) for _ in range(2)]


def test_simulate_takes_the_models_own_step_by_default(fmu, tmp_path):
    """`simulate` without --step: the scenario's dt (2 ms for the constraint model; 0.1 ms for a Hertz
    scenario) — a 1 ms step on a 2 ms model repeated every other sample."""
    import numpy as np
    from fmpy.util import read_csv
    for extra, dt in (([], 2e-3), (["--set", 'scenario="smooth"'], 1e-4)):
        out = tmp_path / f"sim{dt}"
        p = cli(["simulate", fmu, "--stop-time", "0.01", "--out", out, "--no-plots", *extra])
        assert p.returncode == 0, p.stderr
        t = read_csv(str(out / "results.csv"))["time"]
        assert np.allclose(np.diff(t), dt, rtol=1e-6), (extra, np.diff(t)[:3])


_WARNING_CASE = r"""
import os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE, calloc, free
path = sys.argv[1]
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
said = []
def logger(env, instance, status, category, message):
    said.append((status, message.decode() if isinstance(message, bytes) else str(message)))
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier)
fmu.instantiate(callbacks=cb, loggingOn=False)
fmu.setupExperiment(startTime=0.0, stopTime=0.01)
fmu.enterInitializationMode()
fmu.setReal([vr["speed_kmh"]], [10.0])           # below the 5 m/s creep floor: a model warning
fmu.exitInitializationMode()
fmu.doStep(0.0, 0.002)
fmu.terminate(); fmu.freeInstance()
print([(s, m[:60]) for s, m in said if "Warning" in m])
os._exit(0)
"""


def test_a_model_warning_reaches_the_host_log_at_warning_level(fmu):
    """The model's warnings (here the creep floor's, at 10 km/h) are logged to the host at warning level
    (status 1), also with logging off; pythonfmu would have let them go to the process's stderr."""
    p = subprocess.run([sys.executable, "-c", _WARNING_CASE, str(fmu)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    said = __import__("ast").literal_eval(p.stdout.strip().splitlines()[-1])
    assert any(s == 1 and m.startswith("CreepRegularisationWarning: speed 2.78 m/s") for s, m in said), said
