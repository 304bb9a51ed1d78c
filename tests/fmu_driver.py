"""Drives a built FMU through fmpy's low-level API in a fresh process; prints one JSON line.

Run by tests/test_fmu.py as ``python fmu_driver.py CASE FMU`` so that a crash of the FMU or of the
interpreter is caught by the test as a failure, not taken down with it.
"""
import json
import math
import os
import sys

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE
from fmpy.fmi2 import calloc, free

MESSAGES = []


def _logger(env, instance, status, category, message):
    MESSAGES.append(message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message))


def open_fmu(path, name="inst", **start):
    md = read_model_description(path)
    unzip = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(_logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu._cb = cb
    fmu.instantiate(callbacks=cb, loggingOn=True)
    fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    fmu.enterInitializationMode()
    for k, v in start.items():
        if types[k] == "Real":
            fmu.setReal([vr[k]], [float(v)])
        elif types[k] == "Integer":
            fmu.setInteger([vr[k]], [int(v)])
        else:
            fmu.setString([vr[k]], [str(v)])
    return fmu, vr


def outputs(fmu, vr, names=("ws1.L.Q", "ws1.R.Y", "ws2.H", "carbody.az")):
    return [float(x) for x in fmu.getReal([vr[n] for n in names])]


def run(fmu, vr, t0, steps, h=1e-3):
    rows = []
    t = t0
    for hh in ([h] * steps if np.isscalar(h) else h):
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=hh)
        t += hh
        rows.append(outputs(fmu, vr))
    return rows, t


def case_equal_direct(path):
    """FMU output at 1 ms communication steps vs the package advanced at the same points."""
    import vehicle_track_fmu as vtf
    fmu, vr = open_fmu(path, irregularity_seed=5)
    fmu.exitInitializationMode()
    h = [1e-3, 0.7e-3, 1.3e-3, 2.05e-3, 0.25e-3] * 4
    rows, _ = run(fmu, vr, 0.0, None, h)
    sim = vtf.Simulator(vtf.load_scenario("default", ["irregularity.seed=5", "distance_m=200"]))
    ref, t = [], 0.0
    for hh in h:
        t += hh
        sim.advance_to(t)
        o = sim.outputs()
        ref.append([o[n] for n in ("ws1.L.Q", "ws1.R.Y", "ws2.H", "carbody.az")])
    a, b = np.array(rows), np.array(ref)
    rel = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)))
    fmu.terminate()
    fmu.freeInstance()
    return {"max_rel": rel, "n": len(h), "package": vtf.__file__}


def case_rollback(path):
    fmu, vr = open_fmu(path)
    fmu.exitInitializationMode()
    _, t = run(fmu, vr, 0.0, 10)
    state = fmu.getFMUstate()
    blob = fmu.serializeFMUstate(state)
    a, t1 = run(fmu, vr, t, 10)
    fmu.setFMUstate(state)
    b, _ = run(fmu, vr, t, 10)
    fmu2, vr2 = open_fmu(path, name="fresh")
    fmu2.exitInitializationMode()
    fmu2.setFMUstate(fmu2.deSerializeFMUstate(blob))
    c, _ = run(fmu2, vr2, t, 10)
    fmu.freeFMUstate(state)
    for f in (fmu, fmu2):
        f.terminate()
        f.freeInstance()
    return {"rollback_equal": a == b, "serialized_equal": a == c, "first": a[0]}


def case_nan_input(path):
    fmu, vr = open_fmu(path)
    fmu.exitInitializationMode()
    _, t = run(fmu, vr, 0.0, 5)
    state = fmu.getFMUstate()
    ref, _ = run(fmu, vr, t, 5)
    fmu.setFMUstate(state)
    fmu.setReal([vr["ws3.R.irr_z"]], [math.nan])
    status = "ok"
    try:
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
    except Exception as exc:
        status = str(exc)
    fmu.setFMUstate(state)
    fmu.setReal([vr["ws3.R.irr_z"]], [0.0])
    again, _ = run(fmu, vr, t, 5)
    fmu.freeFMUstate(state)
    fmu.terminate()
    fmu.freeInstance()
    return {"status": status, "messages": MESSAGES[-5:], "usable": again == ref}


def _init_status(fmu):
    try:
        fmu.exitInitializationMode()
        status = "ok"
    except Exception as exc:
        status = str(exc)          # fmi2Fatal: no further call is allowed on the instance (FMI 2.0 §2.1.3)
    else:
        fmu.freeInstance()
    return status


def case_bad_param(path):
    fmu, vr = open_fmu(path, speed_kmh=-50.0)
    return {"status": _init_status(fmu), "messages": MESSAGES[-3:]}


def case_missing_scenario(path):
    fmu, vr = open_fmu(path, scenario="/nonexistent/where/my_scenario.toml")
    return {"status": _init_status(fmu), "messages": MESSAGES[-3:]}


def case_bad_step(path):
    fmu, vr = open_fmu(path)
    fmu.exitInitializationMode()
    res = {}
    for h in (0.0, -1e-3):
        try:
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
            res[str(h)] = "ok"
        except Exception as exc:
            res[str(h)] = str(exc)
    fmu.terminate()
    fmu.freeInstance()
    return {"status": res, "messages": MESSAGES[-3:]}


def case_reset(path):
    """fmi2Reset returns the instance to its initial state; a rerun gives the same outputs."""
    fmu, vr = open_fmu(path)
    fmu.exitInitializationMode()
    a, _ = run(fmu, vr, 0.0, 5)
    fmu.reset()
    fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    b, _ = run(fmu, vr, 0.0, 5)
    fmu.terminate()
    fmu.freeInstance()
    return {"same": a == b}


def case_multi(path):
    """Three instances with different parameters in one process, then a second 'co-simulation'."""
    out = {}
    for rnd in range(2):
        insts = [open_fmu(path, name=f"i{k}_{rnd}", speed_kmh=s, irregularity_seed=k + 1)
                 for k, s in enumerate((160.0, 200.0, 250.0))]
        for fmu, vr in insts:
            fmu.exitInitializationMode()
        rows = [run(fmu, vr, 0.0, 20)[0][-1] for fmu, vr in insts]
        st = [fmu.getFMUstate() for fmu, _ in insts]
        for (fmu, _), s in zip(insts, st):
            fmu.setFMUstate(s)
            fmu.freeFMUstate(s)
            fmu.terminate()
            fmu.freeInstance()
        out[f"round{rnd}"] = rows
    return out


if __name__ == "__main__":
    case, path = sys.argv[1], sys.argv[2]
    result = globals()[f"case_{case}"](path)
    print(json.dumps(result))
    sys.stdout.flush()
    # every instance and state is freed by now. pythonfmu can still abort the interpreter's own
    # finalisation when several instances lived in the process ("corrupted double-linked list",
    # pythonfmu issue #228): a controlled exit after flushing, as a master should do (FMI.md)
    os._exit(0)
