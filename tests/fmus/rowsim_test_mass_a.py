"""Test FMU (not a boat): mass 1 on a wall spring, pushed by the coupling force.

m1 x1'' = -k1 x1 + F, F an input; outputs x1, v1. Integrates its state
exactly across a step with the input held (the motion of a forced
undamped oscillator), so the only error left is the coupling's.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class RowsimTestMassA(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.m, self.k, self.x, self.v, self.F = 1.0, 4.0, 1.0, 0.0, 0.0
        for n, u in (("m", "kg"), ("k", "N/m")):
            self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=u))
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed,
                                    getter=lambda: self.x, setter=self._set_x))
        self.register_variable(Real("F", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))
        self.register_variable(Real("v", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

    def _set_x(self, v):
        self.x = v

    def do_step(self, t, h):
        w = math.sqrt(self.k / self.m)
        xe = self.F / self.k
        c, s = math.cos(w * h), math.sin(w * h)
        d = self.x - xe
        self.x, self.v = xe + d * c + self.v / w * s, -d * w * s + self.v * c
        return True
