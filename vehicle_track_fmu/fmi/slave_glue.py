"""FMI life-cycle glue shared by the slaves in fmu_src/ (no FMI import: the slave supplies the status).

Every slave forwards to an adapter of :mod:`vehicle_track_fmu.fmi.interface`.

**No Python exception may reach pythonfmu's C++ wrapper.** It turns one into fmi2Fatal and, in the same
stroke, releases the slave's Python object (``handle_py_exception`` → ``cleanPyObject``), so the host's
next call — even the fmi2Terminate or fmi2FreeInstance the standard allows after an error — dereferences
a freed object and crashes the host (seen: SIGSEGV). So every callback here catches what goes wrong,
logs it at error level naming the cause, leaves the instance as it was, and returns normally:

* doStep returns "not done" (fmi2Discard / FMI 3 discard); the model state is untouched (the adapter
  restores its checkpoint);
* exitInitializationMode records the failure: the instance stays uninitialised and every doStep is
  refused with the reason (the wrapper gives the host fmi2OK for the call itself: it has no way to
  return fmi2Error from Python);
* a rejected setter, a state that cannot be restored, a doStep after terminate: logged, nothing changed.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from ..outputs import OUTPUT_NAMES
from . import state as state_codec


class RejectedState:
    """What deserialisation returns for bytes that are no state of this FMU (it must not raise, see above);
    setting it is refused with the reason."""

    def __init__(self, reason: str):
        self.reason = reason


def model_guid(resources) -> str:
    """The GUID of the FMU whose resources folder this is ('' where there is no modelDescription.xml, as
    while pythonfmu builds the FMU)."""
    try:
        md = Path(resources).parent / "modelDescription.xml"
        return ET.parse(md).getroot().get("guid", "") if md.is_file() else ""
    except (OSError, ET.ParseError, TypeError):
        return ""


# The FMI 3 C layer (fmu_src/fmi3_shim.c) hands the experiment's start and stop time, which pythonfmu3's
# wrapper drops at fmi3EnterInitializationMode, to the slave as a setFloat64 of two values (start, stop or
# NaN) on this value reference: outside the modelDescription, never a host's.
EXPERIMENT_VR = 2_000_000_000


class AdapterSlave:
    """Mixin for pythonfmu / pythonfmu3 slaves with an ``adapter`` and an ``ERROR_STATUS``."""

    ERROR_STATUS = None   # Fmi2Status.error or Fmi3Status.error, set by the slave class
    WARNING_STATUS = None
    OK_STATUS = None
    _rows_key, _rows = None, None     # the last output request's value references and array positions
    _init_error: str | None = None    # why exitInitializationMode failed
    _terminated = False

    def _error(self, message: str) -> None:
        self.log(message, self.ERROR_STATUS)

    def _logging_warnings(self, call, *args):
        """call(*args) with the model's warnings (e.g. CreepRegularisationWarning) logged to the host at
        warning level, once per place as outside an FMU; an exception propagates and logs nothing."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            result = call(*args)
        for w in caught:
            self.log(f"{w.category.__name__}: {w.message}", self.WARNING_STATUS)
        return result

    def announce_runtime(self) -> None:
        """Log (at instantiation) which Python runs the unit and whether its kernels are compiled: a host's
        Python without numba runs the same model interpreted, about 14× slower — said as a warning."""
        import sys
        from .._version import __version__
        from ..physics.compiled import COMPILED, numba
        where = f"vehicle-track-fmu {__version__} on Python {sys.version.split()[0]} ({sys.prefix})"
        if COMPILED:
            self.log(f"{where}; kernels compiled with numba {numba.__version__}", self.OK_STATUS)
        else:
            self.log(f"{where}; numba is not importable (or VTF_DISABLE_NUMBA is set): the kernels run as "
                     "interpreted Python, same results, about 14x slower", self.WARNING_STATUS)

    def setup_experiment_checked(self, start_time, stop_time):
        try:
            self.adapter.setup_experiment(start_time, stop_time)
        except Exception as exc:
            self._init_error = str(exc)
            self._error(f"setupExperiment rejected: {exc}")

    def exit_initialization_mode(self):
        if self._init_error is not None:
            self._error(f"exitInitializationMode: not initialised: {self._init_error}")
            return
        try:
            self._logging_warnings(self.adapter.initialize)
        except Exception as exc:
            self._init_error = str(exc)
            self._error(f"exitInitializationMode failed: {exc}")

    def do_step(self, current_time, step_size):
        if self._terminated:
            self._error("doStep after terminate: the instance is terminated (reset or free it)")
            return False
        if self._init_error is not None:
            self._error(f"doStep refused: the instance is not initialised ({self._init_error})")
            return False
        try:
            self._logging_warnings(self.adapter.do_step, current_time, step_size)
        except Exception as exc:
            self._error(f"doStep rejected: {exc}")
            return False
        self.after_step(current_time + step_size)
        return True

    def after_step(self, t):
        pass

    def terminate(self):
        self._terminated = True

    # setters: a rejected value is logged and not applied (never an exception, see the module's note)
    def _not_settable(self, vr) -> str | None:
        """Why the variable vr cannot be set by the host, or None."""
        var = self.vars.get(vr)
        if var is None:
            return f"set: no variable with value reference {vr}"
        if var.causality.name not in ("input", "parameter"):
            return f"set '{var.name}': a {var.causality.name} variable cannot be set"
        return None

    def _set_checked(self, setter, vrs, values):
        for vr, value in zip(vrs, values):
            why = self._not_settable(vr)
            if why:
                self._error(why)
                continue
            var = self.vars[vr]
            try:
                setter([vr], [value])
            except Exception as exc:
                self._error(f"set '{var.name}' = {value!r} rejected: {exc}")

    def set_real(self, vrs, values):            # FMI 2
        self._set_checked(super().set_real, vrs, values)

    def set_integer(self, vrs, values):
        self._set_checked(super().set_integer, vrs, values)

    def set_string(self, vrs, values):
        self._set_checked(super().set_string, vrs, values)

    def set_boolean(self, vrs, values):
        self._set_checked(super().set_boolean, vrs, values)

    def _set_checked_arrays(self, setter, vrs, values):
        """FMI 3: the values of array variables come flattened over vrs; checked as one call."""
        for vr in vrs:
            why = self._not_settable(vr)
            if why:
                self._error(why)
                return
        try:
            setter(vrs, values)
        except Exception as exc:
            self._error(f"set {[self.vars[vr].name for vr in vrs]} rejected: {exc}")

    def set_float64(self, vrs, values):         # FMI 3
        if list(vrs) == [EXPERIMENT_VR]:          # from the C layer: the experiment (start, stop or NaN)
            start, stop = (list(values) + [float("nan")] * 2)[:2]
            self.setup_experiment_checked(start, None if stop != stop else stop)
            return
        self._set_checked_arrays(super().set_float64, vrs, values)

    def set_int32(self, vrs, values):
        self._set_checked_arrays(super().set_int32, vrs, values)

    # outputs in bulk: pythonfmu's getReal calls one Python getter per variable (≈ 2 µs each, 150
    # outputs per communication step); the vehicle–track adapter holds the step's outputs as one array,
    # the other units as a dict
    def _output_index(self) -> tuple[dict, dict]:
        index = getattr(self, "_vr_output_index", None)
        if index is None:
            position = {name: i for i, name in enumerate(OUTPUT_NAMES)}
            outputs = {vr: v.name for vr, v in self.vars.items() if v.causality.name == "output"}
            index = outputs, {vr: position[n] for vr, n in outputs.items() if n in position}
            self._vr_output_index = index
        return index

    def _bulk_outputs(self, vrs, fallback):
        names, rows = self._output_index()
        try:
            if getattr(self.adapter, "HAS_OUTPUT_VECTOR", False) and self.adapter.sim is not None:
                key = tuple(vrs)                  # hosts ask for the same references every step
                if key != self._rows_key:
                    self._rows_key, self._rows = key, np.array([rows[vr] for vr in vrs], dtype=np.intp)
                return self.adapter.output_vector()[self._rows].tolist()
            out = self.adapter._out
            return [out[names[vr]] for vr in vrs]
        except KeyError:                  # not all outputs: pythonfmu's own getters
            return fallback(vrs)

    def get_real(self, vrs):            # FMI 2
        return self._bulk_outputs(vrs, super().get_real)

    def get_float64(self, vrs):         # FMI 3
        return self._bulk_outputs(vrs, super().get_float64)

    # FMU state: the full internal state, not only the registered variables; as bytes, data only
    # (fmi.state): versioned, typed arrays, checked against this FMU's GUID and parameters
    def _state_identity(self) -> tuple[str, str]:
        return model_guid(self.resources), state_codec.parameters_digest(self.adapter.params)

    def _get_fmu_state(self):
        guid, parameters = self._state_identity()
        return {"guid": guid, "parameters": parameters, "adapter": self.adapter.get_state(),
                "slave": {"init_error": self._init_error, "terminated": self._terminated, **self._slave_state()}}

    def _slave_state(self) -> dict:
        """What a slave class keeps beside the adapter (FMI 3: its time variable)."""
        return {}

    def _set_slave_state(self, st: dict) -> None:
        pass

    def _set_fmu_state(self, state):
        if isinstance(state, RejectedState):
            self._error(f"setFMUstate refused: {state.reason}")
            return
        try:
            guid, parameters = self._state_identity()
            if isinstance(state, bytes):               # deserialized: checked against this instance now
                body = state_codec.decode(state, model=type(self).__name__, guid=guid, parameters=parameters)
                if not isinstance(body, dict):
                    raise state_codec.StateError("not an FMU state of this FMU")
                state = {"guid": guid, "parameters": parameters, **body}
            if not (isinstance(state, dict) and set(state) == {"guid", "parameters", "adapter", "slave"}):
                raise state_codec.StateError("not an FMU state of this FMU")
            if state["guid"] != guid:
                raise state_codec.StateError("the state is from another FMU build (GUID differs)")
            if state["parameters"] != parameters:
                raise state_codec.StateError("the state was taken with other parameter values than this "
                                             "instance's (set the same parameters first)")
            if self.adapter.sim is not None and "sim" not in state["adapter"]:
                raise state_codec.StateError("the state was taken before initialisation; this instance is "
                                             "initialised (reset it to go back to before initialisation)")
            self.adapter.set_state(state["adapter"])
            slave = dict(state["slave"])
            self._init_error, self._terminated = slave.pop("init_error"), slave.pop("terminated")
            self._set_slave_state(slave)
        except Exception as exc:
            self._error(f"setFMUstate refused, the instance is unchanged: {exc}")

    # pythonfmu calls these two on the class, not on an instance: the state carries its identity, and
    # deserialisation keeps the bytes for _set_fmu_state to decode and check against its instance
    @classmethod
    def _fmu_state_to_bytes(cls, state) -> bytes:
        body = {k: state[k] for k in ("adapter", "slave")}
        return state_codec.encode(body, model=cls.__name__, guid=state["guid"], parameters=state["parameters"])

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        return bytes(data) if isinstance(data, (bytes, bytearray)) else RejectedState("no bytes")
