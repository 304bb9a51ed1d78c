"""The project's own co-simulation master for systems of FMUs (fmpy's low-level FMI 2.0 API).

A system file (TOML, ``models/systems/``):

    name = "..."
    step = 1e-3                     # communication step [s]
    stop_time = 1.0                 # [s]
    algorithm = "jacobi"            # jacobi | gauss-seidel
    [fmus.irregularity]
    fmu = "TrackIrregularity"       # a project FMU (built on demand) or a path to an .fmu
    start = { scenario = "default" }
    [fmus.vehicle]
    fmu = "VehicleTrack"
    start = { irregularity_spectrum = "none" }
    [[connections]]
    from = "irregularity.*"         # every output of 'irregularity' ...
    to = "vehicle.*"                # ... to the input of the same name of 'vehicle'
    # or one variable: from = "irregularity.ws1.L.irr_z", to = "vehicle.ws1.L.irr_z"

Fixed communication step. Jacobi: every FMU's inputs are the outputs at the start of the step (one step
of delay per connection), which is what the vehicle–track FMU expects (an input set before doStep(t) is
the sample at t). Gauss–Seidel: FMUs step in the order of the connection graph (upstream first), each
taking its upstream's outputs at the end of the step.
"""
from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ConfigError, read_toml

PROJECT_FMUS = ("VehicleTrack", "TrackIrregularity", "SkyhookSuspension")


@dataclass
class Connection:
    src: str
    src_var: str
    dst: str
    dst_var: str


@dataclass
class System:
    name: str
    step: float
    stop_time: float
    algorithm: str
    fmus: dict          # name -> {"fmu": path or project name, "start": {...}}
    connections: list
    source: str


def load_system(path: str | Path) -> System:
    path = Path(path)
    d = read_toml(path)
    src = str(path)
    for k in d:
        if k not in ("name", "description", "step", "stop_time", "algorithm", "fmus", "connections"):
            raise ConfigError(f"{src}: unknown key '{k}'")
    try:
        step, stop = float(d["step"]), float(d["stop_time"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{src}: keys 'step' and 'stop_time' must be numbers ({exc})") from None
    if not (math.isfinite(step) and step > 0):
        raise ConfigError(f"{src}: key 'step' must be > 0, got {step}")
    if not (math.isfinite(stop) and stop > 0):
        raise ConfigError(f"{src}: key 'stop_time' must be > 0, got {stop}")
    alg = d.get("algorithm", "jacobi")
    if alg not in ("jacobi", "gauss-seidel"):
        raise ConfigError(f"{src}: key 'algorithm' must be 'jacobi' or 'gauss-seidel', got {alg!r}")
    fmus = d.get("fmus")
    if not isinstance(fmus, dict) or not fmus:
        raise ConfigError(f"{src}: key 'fmus' must be a table of FMUs")
    for n, f in fmus.items():
        if not isinstance(f, dict) or "fmu" not in f:
            raise ConfigError(f"{src}: key 'fmus.{n}.fmu' is missing")
    conns = []
    for i, c in enumerate(d.get("connections", [])):
        try:
            a, b = c["from"], c["to"]
        except (KeyError, TypeError):
            raise ConfigError(f"{src}: key 'connections[{i}]' needs 'from' and 'to'") from None
        sa, va = a.split(".", 1)
        sb, vb = b.split(".", 1)
        for s_ in (sa, sb):
            if s_ not in fmus:
                raise ConfigError(f"{src}: key 'connections[{i}]' names unknown FMU '{s_}'")
        conns.append(Connection(sa, va, sb, vb))
    return System(d.get("name", path.stem), step, stop, alg, fmus, conns, src)


def _resolve_fmu(spec: str, base: Path, cache: Path) -> Path:
    if spec in PROJECT_FMUS:
        target = cache / f"{spec}.fmu"
        if not target.is_file():
            from .fmu_build import build_fmu, build_peer
            build_fmu(cache) if spec == "VehicleTrack" else build_peer(spec, cache)
        return target
    p = Path(spec)
    p = p if p.is_absolute() else base / p
    if not p.is_file():
        raise ConfigError(f"FMU not found: {p}")
    return p


class _Unit:
    """One FMU instance in the master."""

    def __init__(self, name, path, start, stop_time):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.name = name
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.inputs = [v.name for v in self.md.modelVariables if v.causality == "input"]
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        for k, v in (start or {}).items():
            if k not in self.vr:
                raise ConfigError(f"FMU '{name}' has no variable '{k}'")
            t = self.type[k]
            if t == "Real":
                self.fmu.setReal([self.vr[k]], [float(v)])
            elif t == "Integer":
                self.fmu.setInteger([self.vr[k]], [int(v)])
            elif t == "Boolean":
                self.fmu.setBoolean([self.vr[k]], [bool(v)])
            else:
                self.fmu.setString([self.vr[k]], [str(v)])
        self.fmu.exitInitializationMode()
        self.out_vrs = [self.vr[n] for n in self.outputs]

    def read(self):
        return dict(zip(self.outputs, self.fmu.getReal(self.out_vrs)))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def _expand(system: System, units: dict) -> list[Connection]:
    out = []
    for c in system.connections:
        if c.src_var == "*" or c.dst_var == "*":
            names = [n for n in units[c.src].outputs if n in set(units[c.dst].inputs)]
            if not names:
                raise ConfigError(f"{system.source}: no output of '{c.src}' matches an input of '{c.dst}'")
            out += [Connection(c.src, n, c.dst, n) for n in names]
        else:
            if c.src_var not in units[c.src].outputs:
                raise ConfigError(f"{system.source}: '{c.src}' has no output '{c.src_var}'")
            if c.dst_var not in units[c.dst].inputs:
                raise ConfigError(f"{system.source}: '{c.dst}' has no input '{c.dst_var}'")
            out.append(c)
    return out


def _order(system: System, conns: list[Connection]) -> list[str]:
    """Upstream first (Kahn's algorithm); a cycle keeps the file's order for the FMUs on it."""
    names = list(system.fmus)
    deps = {n: {c.src for c in conns if c.dst == n and c.src != n} for n in names}
    order = []
    while len(order) < len(names):
        ready = [n for n in names if n not in order and deps[n] <= set(order)]
        order.append(ready[0] if ready else next(n for n in names if n not in order))
    return order


def run_system(system: System | str | Path, cache_dir: str | Path | None = None) -> np.ndarray:
    """Run a system; returns a structured array with 'time' and every '<fmu>.<output>'."""
    if not isinstance(system, System):
        system = load_system(system)
    base = Path(system.source).parent
    tmp = None
    if cache_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="vtf_cosim_")
        cache_dir = tmp.name
    cache = Path(cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    units = {}
    try:
        for n, f in system.fmus.items():
            units[n] = _Unit(n, _resolve_fmu(f["fmu"], base, cache), f.get("start"), system.stop_time)
        conns = _expand(system, units)
        order = _order(system, conns)
        n_steps = int(math.floor(system.stop_time / system.step + 1e-9))
        cols = [("time", float)] + [(f"{n}.{o}", float) for n in units for o in units[n].outputs]
        res = np.zeros(n_steps + 1, dtype=cols)
        latest = {n: u.read() for n, u in units.items()}

        def record(k, t):
            res["time"][k] = t
            for n in units:
                for o, v in latest[n].items():
                    res[f"{n}.{o}"][k] = v

        def set_inputs(n, values):
            mine = [c for c in conns if c.dst == n]
            if mine:
                u = units[n]
                u.fmu.setReal([u.vr[c.dst_var] for c in mine], [values[c.src][c.src_var] for c in mine])

        record(0, 0.0)
        h = system.step
        for k in range(n_steps):
            t = k * h
            if system.algorithm == "jacobi":
                start = {n: dict(v) for n, v in latest.items()}
                for n in order:
                    set_inputs(n, start)
                for n in order:
                    units[n].fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                    latest[n] = units[n].read()
            else:
                for n in order:
                    set_inputs(n, latest)
                    units[n].fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                    latest[n] = units[n].read()
            record(k + 1, (k + 1) * h)
        return res
    finally:
        for u in units.values():
            u.close()
        if tmp is not None:
            tmp.cleanup()
