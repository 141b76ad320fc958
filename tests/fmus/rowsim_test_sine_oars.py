"""Test FMU standing in for another tool's Oars unit (none of rowsim's code).

A stand-in with the Oars interface that a user might export from elsewhere:
the boat-frame force on boat plus crew is a sin^2 pulse along X during the
drive, F_X(t) = F_peak sin^2(pi t_s / tau) for t_s = t mod T < tau, and zero
in the recovery (so its stroke mean is F_peak tau / (2 T)); the moment is
only the crew balance -K_b roll - C_b roll_rate about X. It declares the
hand inputs the boat's SSP connects to an Oars unit and ignores them.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class RowsimTestSineOars(Fmi2Slave):
    description = "sin^2 thrust pulse with the Oars unit's interface (test stand-in)"

    def __init__(self, **kw):
        super().__init__(**kw)
        self.period, self.drive_time, self.peak_force = 2.0, 0.8, 400.0
        self.balance_stiffness, self.balance_damping = 0.0, 0.0
        self.roll = self.roll_rate = 0.0
        self.time = 0.0
        for name, unit in (("period", "s"), ("drive_time", "s"), ("peak_force", "N"),
                           ("balance_stiffness", "N.m/rad"), ("balance_damping", "N.m.s/rad")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed, description=unit))
        for k in range(1, 17):
            for a in "xyz":
                setattr(self, f"hand_{k}_{a}", 0.0)
                self.register_variable(Real(f"hand_{k}_{a}", causality=Fmi2Causality.input))
        for name in ("roll", "roll_rate"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z"):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        initial=Fmi2Initial.exact,
                                        getter=lambda name=name: self.output(name)))

    def output(self, name):
        if name == "force_x":
            ts = math.fmod(self.time, self.period)
            if ts < self.drive_time:
                return self.peak_force * math.sin(math.pi * ts / self.drive_time) ** 2
            return 0.0
        if name == "moment_x":
            return -self.balance_stiffness * self.roll - self.balance_damping * self.roll_rate
        return 0.0

    def do_step(self, t, h):
        self.time = t + h
        return True
