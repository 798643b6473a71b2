"""Claims of the proofs: the fixed-time bounds of eq 29, 40, 46, 49 and Theorem 3."""

from __future__ import annotations

import math

import pytest

from fts_control.core.parameters import build
from fts_control.analysis.theory import KAPPA, fixed_time_bounds


def bounds(**overrides):
    return fixed_time_bounds(build(overrides))


def test_the_bounds_are_finite_and_positive_for_the_papers_gains():
    b = bounds()
    for value in (b.observer, b.compensator, b.compensator_printed, b.reaching, b.sliding, b.sliding_printed,
                  b.band, b.total):
        assert math.isfinite(value) and value > 0.0
    assert b.total == pytest.approx(b.observer + b.compensator + b.reaching + b.sliding)
    assert b.kappa == KAPPA


def test_the_papers_gains_give_these_bounds():
    """Hand-computed from eq 29, 40 (through Lemma 2), 46, 49 (through Lemma 2), kappa = 0.5, n = 2."""
    b = bounds()
    n1, n2 = 80 * 2**1.05, 80 * 2**0.75
    assert b.observer == pytest.approx(2 / (n1 * 0.5 * 0.1) + 2 / (n2 * 0.5 * 0.5))
    a, c = 0.15 * 2**-0.05 * 2**1.05, 0.1 * 2**0.75
    assert b.compensator == pytest.approx(2 / (a * 0.1) + 2 / (c * 0.5))
    assert b.reaching == pytest.approx(2 / (5 * 2**-0.05 * 2**1.05 * 0.5 * 0.1) + 2 / (5 * 2**0.75 * 0.5 * 0.5))
    assert b.sliding == pytest.approx(1 / (5 * 0.3) + 1 / (5 * 0.9))


@pytest.mark.parametrize("name, attribute", [
    ("observer.epsilon1", "observer"), ("observer.epsilon2", "observer"),
    ("compensator.alpha1", "compensator"), ("compensator.alpha2", "compensator"),
    ("reaching.k1", "reaching"), ("reaching.k2", "reaching"),
    ("surface.c1", "sliding"), ("surface.c2", "sliding"),
])
def test_each_bound_grows_as_its_gains_shrink(name, attribute):
    default = build({}).values[name]
    smaller = [v / 4 for v in default] if isinstance(default, list) else default / 4
    assert getattr(bounds(**{name: smaller}), attribute) > getattr(bounds(), attribute)
    assert bounds(**{name: smaller}).total > bounds().total


def test_a_smaller_kappa_gives_larger_bounds_and_kappa_outside_0_1_is_refused():
    config = build({})
    assert fixed_time_bounds(config, 0.25).total > fixed_time_bounds(config, 0.75).total
    with pytest.raises(ValueError, match="kappa"):
        fixed_time_bounds(config, 1.0)


def test_controller_3_is_not_fixed_time_and_controller_2_has_no_compensator_term():
    assert math.isinf(bounds(**{"controller.variant": 3}).total)
    c2 = bounds(**{"controller.variant": 2})
    assert c2.compensator == 0.0 and math.isfinite(c2.total)
    assert math.isinf(bounds(**{"controller.variant": 4}).sliding)
