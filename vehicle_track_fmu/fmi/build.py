"""Build the FMUs with pythonfmu and post-process what pythonfmu leaves out.

``build_fmu(out_dir)`` stages ``fmu_src/vehicle_track_fmi2.py`` with a copy of this package (including
the model data) and runs pythonfmu's builder; then it rewrites modelDescription.xml:

* ``<InitialUnknowns>`` for every output (``fmpy validate`` rejects FMI 2 FMUs without them);
* units (``<UnitDefinitions>`` and ``unit=`` on every Real variable) from the package's output table;
* ``initial`` / ``start`` attributes as FMILib-based hosts (libcosim) expect them.

The FMU bundles the package (``resources/vtf_bundle``) so that it runs in any host Python that has
numpy and scipy, imported under a name unique to the build (see ``fmu_src/vtf_bootstrap.py``).
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import warnings
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .._version import __version__
from ..config import models_dir
from ..outputs import OUTPUTS

PACKAGE_DIR = Path(__file__).resolve().parent.parent      # vehicle_track_fmu/
FMU_SRC = PACKAGE_DIR.parent / "fmu_src"
SLAVES = {2: "vehicle_track_fmi2.py", 3: "vehicle_track_fmi3.py"}
BOOTSTRAP = "vtf_bootstrap.py"
PEERS = {"TrackIrregularity": "track_irregularity_fmi2.py", "SkyhookSuspension": "skyhook_suspension_fmi2.py"}


def _slave_source(fmi_or_file) -> Path:
    fname = SLAVES[fmi_or_file] if isinstance(fmi_or_file, int) else fmi_or_file
    src = FMU_SRC / fname
    if not src.is_file():
        # installed without the repository: the slaves are shipped as package data
        src = PACKAGE_DIR / "fmu_slaves" / fname
    if not src.is_file():
        raise FileNotFoundError(f"FMU slave source {fname} not found (looked in {FMU_SRC})")
    return src


def build_peer(name: str, out_dir: str | Path = "dist") -> Path:
    """Build a peer FMU (FMI 2.0) shipped in fmu_src/, e.g. TrackIrregularity."""
    if name not in PEERS:
        raise ValueError(f"unknown peer FMU {name!r} (have {sorted(PEERS)})")
    return _build(PEERS[name], 2, Path(out_dir) / f"{name}.fmu")


def _build(slave_file: str, fmi: int, final: Path) -> Path:
    """Stage the slave with the bundled package, run pythonfmu(3)'s builder, post-process (FMI 2)."""
    if fmi == 2:
        from pythonfmu.builder import FmuBuilder
        options = dict(canGetAndSetFMUstate=True, canSerializeFMUstate=True)
    else:
        from pythonfmu3.builder import FmuBuilder
        # pythonfmu3 0.3.4 writes canHandleVariableCommunicationStepSize from another option's value
        # unless it is given: the unit takes any step (the FMI 2 unit says so too)
        options = dict(canGetAndSetFMUState=True, canSerializeFMUState=True,
                       canHandleVariableCommunicationStepSize=True)
    final.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="vtf_build_") as tmp:
        tmp = Path(tmp)
        script = tmp / "script" / slave_file
        script.parent.mkdir()
        shutil.copy2(_slave_source(slave_file), script)
        # the slaves' shared bootstrap: beside the script for the build, in resources/ for the FMU
        bootstrap = _slave_source(BOOTSTRAP)
        shutil.copy2(bootstrap, script.parent / BOOTSTRAP)
        pkg = _stage_package(tmp / "stage")
        kernels = _compiled_kernels(pkg.parent, script.parent)
        fmu = Path(FmuBuilder.build_FMU(script, dest=tmp / "fmu", project_files=[pkg, bootstrap], **options))
        _postprocess(fmu, final, fix_model_description if fmi == 2 else _xml_nan, fmi,
                     sys.modules[FmuBuilder.__module__].__file__,
                     {BUNDLE_IN_FMU + name: data for name, data in kernels.items()})
    return final


BUNDLE_IN_FMU = "resources/vtf_bundle/"
# run in a child process: the staged bundle imported as the FMU imports it (under its BUNDLE_NAME, from the
# per-user copy), with the installed package made unimportable, and the default scenario run over 2 m (its
# contact table computed, not read from the disk cache: a new machine computes it, with kernels of its own),
# stepped as the FMU steps it (advance_to and the outputs at each communication point, and once over a
# communication step of several internal steps, which takes them in one compiled run; simulate()'s recording
# kernels an FMU does not use)
WARM_UP = """
import json, sys
from pathlib import Path
sys.modules["vehicle_track_fmu"] = None
sys.path.insert(0, sys.argv[1])
import vtf_bootstrap
pkg = vtf_bootstrap.load_package(sys.argv[2])
scenario = pkg.load_scenario("default", ["distance_m=2", "output_interval=2e-3"])
sim = pkg.Simulator(scenario)
sim.output_vector()                                  # the outputs at initialisation, as a host reads them
for k in range(1, int(scenario.duration / scenario.output_interval) + 1):
    sim.advance_to(k * scenario.output_interval)
    sim.output_vector()
sim.advance_to(sim.time + 3 * scenario.dt)       # a communication step of several steps: one compiled run
sim.output_vector()
print(json.dumps(str(Path(pkg.__file__).parent)))
"""


def _compiled_kernels(resources: Path, bootstrap_dir: Path) -> dict[str, bytes]:
    """The kernels numba compiled on this machine for the staged bundle (``resources/vtf_bundle``), by path in
    the bundle, for the FMU to carry (``resources/vtf_bundle/**/__pycache__``): its first instance on a machine
    then loads them instead of compiling them (tens of seconds), where the host's numba version and CPU are the
    builder's; elsewhere numba compiles as before.

    They are compiled in the bundle itself, imported under its own name as an FMU imports it: compiled code
    refers to the kernels it calls by module name, so kernels compiled in the installed package would import
    ``vehicle_track_fmu`` in the host — absent in most. A child process runs the default scenario over 2 m in
    the bundle's per-user copy (the one its FMU instances use, so a second build of the same sources, or the
    FMU run before, leaves little to compile) — again if that compiled anything; the kernels a run that compiled
    nothing loaded are shipped (numba's cache log names them: the fused ones, not their callees, which a cached
    caller does not load), so what an FMU carries does not depend on what ran before the build. The peer FMUs
    carry them too although they run none: they bundle the same package under the same name, and whichever of
    a co-simulation's FMUs is instantiated first makes the per-user copy the others use. pythonfmu leaves
    ``__pycache__`` out of the FMU, so they are added in post-processing."""
    from ..physics import compiled
    if not compiled.CACHE_KEYED_BY_PHYSICS_SOURCES:
        return {}
    env = dict(os.environ, NUMBA_DEBUG_CACHE="1", VTF_NO_SETUP_CACHE="1")
    for _ in range(2):      # a run that compiled (callees too) is followed by one that loads what a run needs
        run = subprocess.run([sys.executable, "-c", WARM_UP, str(bootstrap_dir), str(resources)], capture_output=True,
                             text=True, env=env)
        if run.returncode != 0:
            warnings.warn("the FMU is built without compiled kernels (its first instance compiles them): the warm-up "
                          f"run failed: {(run.stderr.strip().splitlines() or ['?'])[-1]}", stacklevel=3)
            return {}
        if "[cache] data saved to" not in run.stdout:
            break
    root = Path(json.loads(run.stdout.strip().splitlines()[-1]))
    # numba's cache log names every index and data file the last run loaded: those, and only those
    used = {Path(m).resolve() for m in re.findall(r"^\[cache\] (?:index|data) loaded from '(.+)'$", run.stdout,
                                                  flags=re.M)}
    return {name: path.read_bytes() for name, path in compiled.current_kernel_cache(root).items() if path in used}


def _stage_package(dest: Path) -> Path:
    """Copy the package and its model data as ``vtf_bundle/`` with a unique import name."""
    pkg = PACKAGE_DIR
    target = dest / "vtf_bundle"
    shutil.copytree(pkg, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "models"))
    shutil.copytree(models_dir(), target / "models", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    digest = hashlib.sha256()
    for f in sorted(target.rglob("*")):
        if f.is_file():
            digest.update(f.relative_to(target).as_posix().encode())
            digest.update(f.read_bytes())
    (target / "BUNDLE_NAME").write_text(f"_vtf_{__version__.replace('.', '_')}_{digest.hexdigest()[:10]}\n")
    return target


def build_fmu(out_dir: str | Path = "dist", fmi: int = 2) -> Path:
    """Build VehicleTrack.fmu (FMI 2.0 with pythonfmu, or 3.0 with pythonfmu3) into out_dir."""
    if fmi not in SLAVES:
        raise ValueError(f"FMI version {fmi} is not available (have {sorted(SLAVES)})")
    return _build(SLAVES[fmi], fmi, Path(out_dir) / "VehicleTrack.fmu")


def _check_binary(files: dict, fmi: int, builder_file: str) -> None:
    """The builder must have put its Linux binary in: an FMU without it is refused, not cached. It finds
    none when the pythonfmu imported is an FMU's bundled copy (resources/pythonfmu, first on sys.path once
    an FMU was instantiated in this process before pythonfmu itself was imported)."""
    folder = C_LAYERS[fmi][1]
    if not any(n.startswith(folder) and n.endswith(".so") for n in files):
        raise RuntimeError(f"the FMU builder put no binary in {folder} (its pythonfmu is "
                           f"{Path(builder_file).parent}, which has none: an FMU's bundled copy, imported because "
                           "an FMU was instantiated in this process first); build the FMUs before running any, "
                           "or in a fresh process")


def _postprocess(src: Path, dest: Path, fix, fmi: int, builder_file: str, kernels: dict[str, bytes]) -> None:
    with zipfile.ZipFile(src) as z:
        files = {n: z.read(n) for n in z.namelist()}
    _check_binary(files, fmi, builder_file)
    files.update(kernels)
    xml = files["modelDescription.xml"].decode("utf-8")
    files["modelDescription.xml"] = fix(xml).encode("utf-8")
    _add_c_layer(files, fmi)
    tmp = dest.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for n, data in files.items():
            z.writestr(n, data)
    tmp.replace(dest)


_INPUT_UNITS = {"irr_z": "m", "irr_y": "m", "F_act": "N", "curvature": "1/m", "cant": "m", "b1L": "m/s", "b1R": "m/s", "b2L": "m/s", "b2R": "m/s",
                "c_sky": "N.s/m", "force_limit": "N"}


# the C layer in front of pythonfmu's Linux binary, per FMI version: (source, binaries folder)
C_LAYERS = {2: ("fmi2_shim.c", "binaries/linux64/"), 3: ("fmi3_shim.c", "binaries/x86_64-linux/")}


def _fmi3_headers() -> Path | None:
    """The FMI 3.0 standard's C headers, as pythonfmu3 ships them for its own build."""
    try:
        import pythonfmu3
    except ImportError:
        return None
    d = Path(pythonfmu3.__file__).resolve().parent / "pythonfmu-export" / "src" / "fmi"
    return d if (d / "fmi3Functions.h").is_file() else None


def _python_setup(guid: str) -> str:
    """resources/vtf_python.txt: what the C layer needs to start this Python in a host that has none."""
    import site
    import sys
    import sysconfig
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    lines = [f"guid={guid}", f"libpython={Path(libdir or '') / (soname or '')}", f"home={sys.base_prefix}"]
    seen = []
    for d in [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *site.getsitepackages()]:
        if d not in seen and Path(d).is_dir():
            seen.append(d)
            lines.append(f"path={d}")
    return "\n".join(lines) + "\n"


def _add_c_layer(files: dict, fmi: int) -> bool:
    """Put the C layer (fmu_src/fmi2_shim.c or fmi3_shim.c with vtf_c_layer.h, compiled here) in front of
    pythonfmu's Linux binary: <id>.so becomes the layer, pythonfmu's library <id>_pythonfmu.so. Without a
    C compiler (or, for FMI 3, the standard's headers) the FMU keeps pythonfmu's binary alone (it then
    needs the LD_PRELOAD recipe in C hosts) and a warning says so."""
    source, folder = C_LAYERS[fmi]
    binaries = [n for n in files if n.startswith(folder) and n.endswith(".so")]
    if len(binaries) != 1:
        return False
    cc = shutil.which("cc") or shutil.which("gcc")
    includes = [_slave_source(source).parent]
    if fmi == 3:
        includes.append(_fmi3_headers())
    if cc is None or None in includes:
        why = "no C compiler" if cc is None else "pythonfmu3's FMI 3 headers not found"
        warnings.warn(f"{why}: the FMU is built without its C layer (in C hosts it needs LD_PRELOAD of "
                      "libpython, and exitInitializationMode reports an invalid parameter as OK after logging it)")
        return False
    root = ET.fromstring(files["modelDescription.xml"].decode("utf-8"))
    guid = root.get("guid") or root.get("instantiationToken") or ""
    with tempfile.TemporaryDirectory(prefix="vtf_shim_") as tmp:
        out = Path(tmp) / "layer.so"
        p = subprocess.run([cc, "-shared", "-fPIC", "-O2", *[f"-I{d}" for d in includes], "-o", str(out),
                            str(_slave_source(source)), "-ldl"], capture_output=True, text=True)
        if p.returncode != 0:
            warnings.warn(f"the FMU's C layer did not compile ({p.stderr.strip()[:300]}); built without it")
            return False
        lib = binaries[0]
        files[lib[:-3] + "_pythonfmu.so"] = files[lib]
        files[lib] = out.read_bytes()
    files["resources/vtf_python.txt"] = _python_setup(guid).encode()
    return True


def _xml_nan(xml: str) -> str:
    """Python writes NaN as 'nan'; XML Schema's xs:double spells it 'NaN' (the parameters' start values
    that mean "the scenario's value")."""
    return xml.replace('start="nan"', 'start="NaN"')


def fix_model_description(xml: str) -> str:
    xml = _xml_nan(xml)
    root = ET.fromstring(xml)
    units = {o.name: o.unit for o in OUTPUTS}
    mv = root.find("ModelVariables")
    used = set()
    outputs = []
    for i, sv in enumerate(mv.findall("ScalarVariable"), 1):
        name = sv.get("name")
        real = sv.find("Real")
        if real is not None:
            unit = units.get(name) or _INPUT_UNITS.get(name.rsplit(".", 1)[-1])
            if name in ("speed_kmh",):
                unit = "km/h"
            elif name in ("dt",):
                unit = "s"
            elif name in ("start_x", "irregularity_sigma", "irregularity_mu"):
                unit = "m"
            if unit and unit != "1":
                real.set("unit", unit)
                used.add(unit)
        if sv.get("causality") == "output":
            outputs.append(i)
            sv.attrib.pop("initial", None)
            if real is not None:
                real.attrib.pop("start", None)      # outputs with initial="calculated" carry no start
            sv.set("initial", "calculated")
    if used:
        ud = ET.Element("UnitDefinitions")
        for u in sorted(used):
            ET.SubElement(ud, "Unit", name=u)
        idx = list(root).index(mv)
        # UnitDefinitions precede TypeDefinitions, LogCategories, DefaultExperiment, ModelVariables
        before = [c.tag for c in root]
        pos = min([before.index(t) for t in ("TypeDefinitions", "LogCategories", "DefaultExperiment")
                   if t in before] + [idx])
        root.insert(pos, ud)
    ms = root.find("ModelStructure")
    for old in ms.findall("InitialUnknowns"):
        ms.remove(old)
    if outputs:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for i in outputs:
            ET.SubElement(iu, "Unknown", index=str(i))
    out = ET.tostring(root, encoding="unicode")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + out
