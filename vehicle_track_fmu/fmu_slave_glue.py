"""FMI life-cycle glue shared by the slaves in fmu_src/ (no FMI import: the slave supplies the status).

Every slave forwards to an adapter of :mod:`fmu_interface`. pythonfmu turns a Python exception in doStep
into a host crash and has no fmi2Error for doStep, so a rejected step is logged at error level and
returned as "not done" (fmi2Discard / fmi3 discard); the model state is untouched.
"""
from __future__ import annotations

import pickle


class AdapterSlave:
    """Mixin for pythonfmu / pythonfmu3 slaves with an ``adapter`` and an ``ERROR_STATUS``."""

    ERROR_STATUS = None   # Fmi2Status.error or Fmi3Status.error, set by the slave class

    def exit_initialization_mode(self):
        try:
            self.adapter.initialize()
        except Exception as exc:
            self.log(str(exc), self.ERROR_STATUS)
            raise

    def do_step(self, current_time, step_size):
        try:
            self.adapter.do_step(current_time, step_size)
        except Exception as exc:
            self.log(f"doStep rejected: {exc}", self.ERROR_STATUS)
            return False
        self.after_step(current_time + step_size)
        return True

    def after_step(self, t):
        pass

    def terminate(self):
        pass

    # FMU state: the full internal state, not only the registered variables
    def _get_fmu_state(self):
        return self.adapter.get_state()

    def _set_fmu_state(self, state):
        self.adapter.set_state(state)

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        return pickle.loads(state)
