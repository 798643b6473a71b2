"""The fixed-time bounds of the paper's proofs (eq 29, 40, 46, 49; Theorem 3), from a SystemConfig.

Every bound is an upper bound on a settling time in seconds, independent of the initial state
(that is what "fixed-time" means). How each printed formula is read:

kappa
    Lemma 3 (eq 6) holds for any 0 < kappa < 1 and the bounds scale as 1/kappa; the paper never
    fixes kappa. :data:`KAPPA` = 0.5 is used unless the caller passes another value. A larger
    kappa gives a smaller time but a larger residual set (eq 5).

T_DO, eq 29 (observer)
    Printed as ``(1/n1) (2 / (kappa (a1 - 1))) + 2 / (n2 kappa (1 - a2))`` with
    ``n1 = eps1 2^((a1+1)/2)``, ``n2 = eps2 2^((a2+1)/2)``. This is Lemma 3 applied to eq 28
    (exponents (a1+1)/2 > 1 and (a2+1)/2 < 1) and is used as printed.

T_a, eq 40 (compensator)
    Garbled: the first term lacks the factor (omega1 - 1), the second the factor 2, and the text
    names kappa_1 although no kappa appears. Eq 39 has no perturbation term, so Lemma 2 (eq 3)
    applies to ``dV2 <= -A V2^((1+w1)/2) - B V2^((1+w2)/2)`` with
    ``A = alpha1 n^((1-w1)/2) 2^((1+w1)/2)``, ``B = alpha2 2^((1+w2)/2)``, giving
    ``T_a = 2 / (A (w1 - 1)) + 2 / (B (1 - w2))``: that is :attr:`Bounds.compensator`. The
    printed value is kept as :attr:`Bounds.compensator_printed`. alpha1, alpha2 are the
    compensator's (``compensator.alpha1/2``, the values Section 5 gives), not eq 13's; omega1,
    omega2 are the reaching law's, as in eq 34. With the default 'driven' law of the core,
    eta is driven by alpha3 dtau while the actuator saturates; the bound is the decay time of eta
    once the saturation has ended. T_a is 0 when the compensator is off (no
    auxiliary system).

T_r, eq 46 (reaching)
    Used as printed: ``2 / (lmin(K1) n^((1-w1)/2) 2^((1+w1)/2) kappa (w1 - 1)) +
    2 / (lmin(K2) 2^((1+w2)/2) kappa (1 - w2))``. Note eq 45 drops the ``+ V3`` term it creates
    from Young's inequality (44) without justification; the bound is the paper's. It is inf for
    controller 3 (K1 = 0: finite-time, not fixed-time).

T_s, eq 49 (sliding)
    Printed as ``(1/C1) mu2 / (1 - mu2) + (1/C2) / (mu3 - 1)``. Lemma 2 applied to eq 48
    (exponents mu2 < 1, mu3 > 1) gives ``1 / (C1 (1 - mu2)) + 1 / (C2 (mu3 - 1))``; the printed
    mu2 in the numerator does not follow from Lemma 2 and makes the bound smaller. The Lemma 2
    reading is :attr:`Bounds.sliding` (lmin of C1, C2); the printed one is
    :attr:`Bounds.sliding_printed`. Eq 49 covers |e| >= delta only; inside |e| < delta the paper
    shows asymptotic convergence (eq 52). This package adds :attr:`Bounds.band`, the time to go
    from |e| = delta to the settling band under the slowest linear rate of eq 50,
    ``lambda = lmin(C1) alpha2 delta^delta`` (eq 13's alpha2): ``ln(delta / band) / lambda``.
    It is not in the paper. T_s is inf for controller 3 (C2 = 0) and controller 4 (another
    surface).

Theorem 3
    ``T <= T_DO + T_a + T_r + T_s`` (:attr:`Bounds.total`); :attr:`Bounds.total_to_band` adds
    :attr:`Bounds.band` so that it can be held against a settling time measured with a band.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..core.functions import surface_alphas
from ..core.parameters import SystemConfig

KAPPA = 0.5


@dataclass(frozen=True)
class Bounds:
    """Fixed-time bounds [s] (inf where the paper's argument does not apply)."""

    kappa: float
    observer: float  # T_DO, eq 29
    compensator: float  # T_a, eq 40 read through Lemma 2
    compensator_printed: float  # T_a, eq 40 as printed
    reaching: float  # T_r, eq 46
    sliding: float  # T_s, eq 49 read through Lemma 2
    sliding_printed: float  # T_s, eq 49 as printed
    band: float  # |e| from delta to the settling band, eq 50 (this package's addition)

    @property
    def total(self) -> float:
        """Theorem 3: T <= T_DO + T_a + T_r + T_s."""
        return self.observer + self.compensator + self.reaching + self.sliding

    @property
    def total_to_band(self) -> float:
        return self.total + self.band

    def as_dict(self) -> dict[str, float]:
        values = asdict(self)
        values["total"] = self.total
        values["total_to_band"] = self.total_to_band
        return values

    def lines(self) -> list[str]:
        """Human-readable lines, for the summaries of `simulate`, `study` and the nodes."""
        f = _seconds
        return [
            f"fixed-time bounds (kappa = {self.kappa:g}):",
            f"  T_DO (observer, eq 29)      <= {f(self.observer)}",
            f"  T_a  (compensator, eq 40)   <= {f(self.compensator)}  (as printed: {f(self.compensator_printed)})",
            f"  T_r  (reaching, eq 46)      <= {f(self.reaching)}",
            f"  T_s  (sliding, eq 49)       <= {f(self.sliding)}  (as printed: {f(self.sliding_printed)})",
            f"  T = T_DO + T_a + T_r + T_s  <= {f(self.total)}  (+ {f(self.band)} from |e| = delta to the band)",
        ]


def _seconds(value: float) -> str:
    return f"{value:.3g} s" if math.isfinite(value) else "none (not fixed-time)"


def _two_power_bound(a: float, p_high: float, b: float, p_low: float, kappa: float = 1.0) -> float:
    """Lemma 2 (kappa = 1) / Lemma 3: settling bound of dV <= -a V^p_high - b V^p_low, with
    p_high > 1 > p_low; inf when a or b is not positive."""
    if a <= 0.0 or b <= 0.0:
        return math.inf
    return 1.0 / (a * kappa * (p_high - 1.0)) + 1.0 / (b * kappa * (1.0 - p_low))


def fixed_time_bounds(config: SystemConfig, kappa: float = KAPPA) -> Bounds:
    """The bounds of the docstring of this module for ``config`` (its controller variant's
    gains, after the preset), with 0 < kappa < 1."""
    if not 0.0 < kappa < 1.0:
        raise ValueError(f"kappa = {kappa!r} must be in (0, 1) (Lemma 3)")
    n = len(config.joint_names)
    observer, reaching = config.observer, config.controller.reaching
    surface, compensator = config.controller.surface, config.controller.compensator
    w1, w2 = reaching.omega1, reaching.omega2

    # eq 29: Lemma 3 on eq 28, V' = s1^2 / 2.
    n1 = observer.epsilon1 * 2.0 ** ((observer.a1 + 1.0) / 2.0)
    n2 = observer.epsilon2 * 2.0 ** ((observer.a2 + 1.0) / 2.0)
    t_do = _two_power_bound(n1, (observer.a1 + 1.0) / 2.0, n2, (observer.a2 + 1.0) / 2.0, kappa)

    # eq 40: Lemma 2 on eq 39, V2 = eta^T eta / 2.
    if compensator.enabled:
        a = compensator.alpha1 * n ** ((1.0 - w1) / 2.0) * 2.0 ** ((1.0 + w1) / 2.0)
        b = compensator.alpha2 * 2.0 ** ((1.0 + w2) / 2.0)
        t_a = _two_power_bound(a, (1.0 + w1) / 2.0, b, (1.0 + w2) / 2.0)
        t_a_printed = 1.0 / (compensator.alpha1 * n ** ((1.0 - w1) / 2.0) * 2.0 ** ((w1 - 1.0) / 2.0)) + 1.0 / (
            b * (1.0 - w2)
        )
    else:
        t_a = t_a_printed = 0.0

    # eq 46: Lemma 3 on eq 45, V3 = s^T s / 2.
    a = float(np.min(reaching.k1)) * n ** ((1.0 - w1) / 2.0) * 2.0 ** ((1.0 + w1) / 2.0)
    b = float(np.min(reaching.k2)) * 2.0 ** ((1.0 + w2) / 2.0)
    t_r = _two_power_bound(a, (1.0 + w1) / 2.0, b, (1.0 + w2) / 2.0, kappa)

    # eq 49: Lemma 2 on eq 48, per joint; the slowest joint (lmin of C1, C2).
    c1, c2 = float(np.min(surface.c1)), float(np.min(surface.c2))
    alpha1, alpha2, mu1, mu2 = surface_alphas(surface.delta)
    fixed_time_surface = surface.kind == 0
    if fixed_time_surface and c2 > 0.0:
        t_s = 1.0 / (c1 * (1.0 - mu2)) + 1.0 / (c2 * (surface.mu3 - 1.0))
        t_s_printed = mu2 / (c1 * (1.0 - mu2)) + 1.0 / (c2 * (surface.mu3 - 1.0))
    else:
        t_s = t_s_printed = math.inf
    band_width = config.values["metrics.settling_band"]
    if fixed_time_surface and band_width < surface.delta:
        rate = c1 * alpha2 * surface.delta**surface.delta
        t_band = math.log(surface.delta / band_width) / rate
    elif fixed_time_surface:
        t_band = 0.0
    else:
        t_band = math.inf
    return Bounds(kappa, t_do, t_a, t_a_printed, t_r, t_s, t_s_printed, t_band)
