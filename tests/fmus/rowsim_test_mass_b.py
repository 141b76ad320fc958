"""Test FMU (not a boat): mass 2 on a wall spring, joined to mass 1 by a spring.

m2 x2'' = -k2 x2 - kc (x2 - x1), x1 an input; outputs x2, v2 and the
coupling spring's force on mass 1, F = kc (x2 - x1). Exact integration with
the input held. do_step fails (returns False) once t reaches fail_time,
for the master's error test.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class RowsimTestMassB(Fmi2Slave):
    def __init__(self, **kw):
        super().__init__(**kw)
        self.m, self.k, self.kc, self.x, self.v, self.x1 = 1.0, 2.0, 3.0, 0.0, 0.0, 0.0
        self.fail_time = 1e300
        for n in ("m", "k", "kc", "fail_time"):
            self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        self.register_variable(Real("x1", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))
        self.register_variable(Real("v", causality=Fmi2Causality.output, initial=Fmi2Initial.exact))
        self.register_variable(Real("F", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    getter=lambda: self.kc * (self.x - self.x1)))

    def do_step(self, t, h):
        if t >= self.fail_time:
            return False
        kk = self.k + self.kc
        w = math.sqrt(kk / self.m)
        xe = self.kc * self.x1 / kk
        c, s = math.cos(w * h), math.sin(w * h)
        d = self.x - xe
        self.x, self.v = xe + d * c + self.v / w * s, -d * w * s + self.v * c
        return True
