"""Quarter-car vehicle parameters and the quantities derived from them.

Pure numerics, no I/O. SI units throughout: kg, N/m, N s/m, Hz, m.

References
----------
.. [1] N. Pletschen, S. Spirk, B. Lohmann, "Frequency-Selective Adaptive Control of a
       Hybrid Suspension System", Sect. 2.1 (mc = 500 kg, mw = 70 kg, fc,p = 1.1 Hz, Dc,p = 0.21).
.. [2] C. Whitlock, "Force Controlled Semi-active Damping in Vehicle Suspension Systems",
       Table 1 (M1 = 267 kg, M2 = 36.6 kg, K1 = 18 400 N/m, K2 = 187 000 N/m, Bp = 1 398 N s/m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

G = 9.81  # [m/s^2], docs/model.md section 1


def stiffness_from_frequency(mass, freq_hz):
    """Spring rate [N/m] giving the undamped natural frequency ``freq_hz`` [Hz] for ``mass`` [kg]
    (floats or numpy arrays)."""
    return mass * (2.0 * math.pi * freq_hz) ** 2


def damping_from_ratio(ratio, stiffness, mass):
    """Damping coefficient [N s/m] for damping ratio ``ratio`` [-] of ``mass`` [kg] on ``stiffness`` [N/m]
    (floats or numpy arrays; a float stays a float)."""
    root = np.sqrt(stiffness * mass)
    return 2.0 * ratio * (float(root) if np.ndim(root) == 0 else root)


@dataclass(frozen=True)
class Vehicle:
    """Quarter-car parameters.

    Parameters
    ----------
    mc, mw : float
        Chassis (sprung) and wheel (unsprung) mass [kg].
    cw, dw : float
        Tire stiffness [N/m] and tire damping [N s/m].
    fc_phys, Dc_phys : float
        Natural frequency [Hz] and damping ratio [-] of the physical coil spring and the passive
        (medium) damper setting, both referred to the chassis mass alone.
    f_cut : float
        Cut-off [Hz] of the first-order low/high-pass pair of the frequency-selective models
        (the spring-mount actuator bandwidth).
    f_scale : float or None
        Frequency [Hz] at which Type 2 realises ``c_low`` and ``d_low`` exactly; ``None`` means ``fc_phys``.
    c_phys_override, d_phys_override : float or None
        Explicit coil-spring rate [N/m] and passive damping [N s/m]; when given they win over
        ``fc_phys`` / ``Dc_phys`` (the second paper states its car this way).
    zcw_min, zcw_max : float
        Suspension travel limits [m] for ``travel_ok`` (deflection ``zc - zw``; negative = compression).
    d_high_ref : {"c_low", "c_phys"}
        Stiffness that ``Dc_high`` of the frequency-selective models refers to in
        ``d_high = 2 Dc_high sqrt(c mc)``; ``c_low`` by default (the paper does not say; see
        docs/model.md section 1).
    damper_asymmetry : float
        ``r = d_tension / d_compression`` [-] of the reference models' damping part (1: symmetric;
        the first paper linearises its damper separately in both directions; typical 2-4).
    """

    mc: float = 500.0
    mw: float = 70.0
    cw: float = 250_000.0
    dw: float = 0.0
    fc_phys: float = 1.1
    Dc_phys: float = 0.21
    f_cut: float = 5.0
    f_scale: float | None = None
    c_phys_override: float | None = None
    d_phys_override: float | None = None
    zcw_min: float = -0.10
    zcw_max: float = 0.10
    d_high_ref: str = "c_low"
    damper_asymmetry: float = 1.0
    g: float = G

    @property
    def c_phys(self) -> float:
        """Coil-spring rate [N/m]."""
        if self.c_phys_override is not None:
            return self.c_phys_override
        return stiffness_from_frequency(self.mc, self.fc_phys)

    @property
    def d_phys(self) -> float:
        """Passive damping coefficient [N s/m] (the second paper's ``Bp``)."""
        if self.d_phys_override is not None:
            return self.d_phys_override
        return damping_from_ratio(self.Dc_phys, self.c_phys, self.mc)

    @property
    def fc_passive(self) -> float:
        """Undamped chassis natural frequency of the passive car [Hz], ``sqrt(c_phys/mc)/(2 pi)``."""
        return math.sqrt(self.c_phys / self.mc) / (2.0 * math.pi)

    @property
    def Dc_passive(self) -> float:
        """Chassis damping ratio of the passive car [-], ``d_phys / (2 sqrt(c_phys mc))``."""
        return self.d_phys / (2.0 * math.sqrt(self.c_phys * self.mc))

    @property
    def f_scale_hz(self) -> float:
        """Type 2 design frequency [Hz]."""
        return self.fc_passive if self.f_scale is None else self.f_scale

    @property
    def T(self) -> float:
        """Filter time constant [s], ``1/(2 pi f_cut)``."""
        return 1.0 / (2.0 * math.pi * self.f_cut)

    @property
    def Fstat(self) -> float:
        """Static tire load [N], ``(mc + mw) g``."""
        return (self.mc + self.mw) * self.g

    @property
    def fdyn_limit(self) -> float:
        """Road-holding limit on ``rms(Fdyn)`` [N]: ``Fstat/3`` (first paper, eq. 1)."""
        return self.Fstat / 3.0

    def with_(self, **changes) -> Vehicle:
        """Copy with some fields changed."""
        return replace(self, **changes)


def whitlock_vehicle() -> Vehicle:
    """The second paper's typical car (Table 1 there): explicit spring rate and passive damping."""
    return Vehicle(mc=267.0, mw=36.6, cw=187_000.0, dw=0.0,
                   c_phys_override=18_400.0, d_phys_override=1_398.0)
