"""The layer contract's combine rules and the inflation layer's formula."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from backend.planning import (
    COMBINE_RULES,
    INSCRIBED,
    LETHAL,
    NO_INFORMATION,
    WARTHOG_CIRCUMSCRIBED_RADIUS_M,
    WARTHOG_INSCRIBED_RADIUS_M,
    InflationParams,
    Layer,
    combine_layers,
    inflation_values,
    obstacle_distance,
)

U = NO_INFORMATION


def row(*values: int) -> np.ndarray:
    return np.array([values], np.uint8)


def test_combine_rules_are_the_three_of_nav2() -> None:
    assert COMBINE_RULES == ("overwrite", "maximum", "add")


def test_overwrite_replaces_except_where_the_layer_has_no_opinion() -> None:
    base = Layer("base", row(10, 20, 30, 254), "overwrite")
    top = Layer("top", row(5, U, 200, 0), "overwrite")
    assert combine_layers([base, top], (1, 4)).tolist() == [[5, 20, 200, 0]]


def test_maximum_keeps_the_larger() -> None:
    base = Layer("base", row(10, 20, 30, 254, U), "overwrite")
    top = Layer("top", row(5, U, 200, 253, 7), "maximum")
    assert combine_layers([base, top], (1, 5)).tolist() == [[10, 20, 200, 254, 7]]


def test_add_sums_graded_costs_capped_and_never_lowers_an_obstacle() -> None:
    base = Layer("base", row(10, 200, 254, 10, 253, U, 30), "overwrite")
    top = Layer("top", row(5, 100, 10, 254, 254, 40, U), "add")
    assert combine_layers([base, top], (1, 7)).tolist() == [[15, 252, 254, 254, 254, 40, 30]]


def test_order_matters_and_unset_cells_stay_unknown() -> None:
    a = Layer("a", row(100, U), "overwrite")
    b = Layer("b", row(50, U), "overwrite")
    assert combine_layers([a, b], (1, 2)).tolist() == [[50, U]]
    assert combine_layers([b, a], (1, 2)).tolist() == [[100, U]]


def test_layer_refuses_unknown_rules_and_bad_arrays() -> None:
    with pytest.raises(ValueError, match="combine rule 'min'"):
        Layer("x", row(1), "min")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="uint8"):
        Layer("x", np.zeros((2, 2), np.int32))
    with pytest.raises(ValueError, match="master grid"):
        combine_layers([Layer("x", row(1, 2))], (1, 3))


def test_warthog_footprint_defaults() -> None:
    p = InflationParams()
    assert p.inscribed_radius == WARTHOG_INSCRIBED_RADIUS_M == pytest.approx(0.69)
    assert WARTHOG_CIRCUMSCRIBED_RADIUS_M == pytest.approx(math.hypot(0.76, 0.69))
    assert (p.inflation_radius, p.cost_scaling_factor) == (2.5, 3.0)


def test_inflation_values_at_the_formulas_breakpoints() -> None:
    d = np.array([[0.0, 0.3, 0.69, 0.7, 1.0, 2.0, 2.5, 2.51]])
    got = inflation_values(d)
    expected = [LETHAL, INSCRIBED, INSCRIBED]
    expected += [math.floor(252 * math.exp(-3.0 * (x - 0.69))) for x in (0.7, 1.0, 2.0, 2.5)]
    expected += [0]
    assert got.tolist() == [expected]


@pytest.mark.parametrize("resolution", [1.0, 0.25])
def test_inflation_around_one_obstacle_follows_the_formula(resolution: float) -> None:
    lethal = np.zeros((25, 25), bool)
    lethal[12, 12] = True
    params = InflationParams(inscribed_radius=0.69, inflation_radius=2.5, cost_scaling_factor=3.0)
    values = inflation_values(obstacle_distance(lethal, resolution), params)
    rr, cc = np.mgrid[0:25, 0:25]
    d = np.hypot(rr - 12, cc - 12) * resolution
    for r, c in [(12, 12), (12, 13), (13, 14), (12, 15), (15, 16), (12, 24), (0, 0)]:
        dist = d[r, c]
        if dist == 0:
            want = LETHAL
        elif dist <= 0.69:
            want = INSCRIBED
        elif dist <= 2.5:
            want = math.floor(252 * math.exp(-3.0 * (dist - 0.69)))
        else:
            want = 0
        assert values[r, c] == want, (r, c, dist)
    # at 0.25 m per cell the Warthog's inscribed ring is two cells wide
    if resolution == 0.25:
        assert values[12, 14] == INSCRIBED and values[12, 15] < INSCRIBED


def test_no_obstacles_means_no_inflation() -> None:
    d = obstacle_distance(np.zeros((4, 4), bool), 1.0)
    assert np.isinf(d).all()
    assert (inflation_values(d) == 0).all()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"inscribed_radius": -1.0}, "inscribed_radius"),
        ({"cost_scaling_factor": float("nan")}, "cost_scaling_factor"),
        ({"inscribed_radius": 3.0, "inflation_radius": 2.0}, "at least the inscribed"),
    ],
)
def test_inflation_params_are_validated(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        InflationParams(**kwargs)


values = arrays(np.uint8, 32, elements=st.integers(0, 255))


@given(values, values)
def test_combine_rule_invariants(base: np.ndarray, top: np.ndarray) -> None:
    base, top = base.reshape(1, 32), top.reshape(1, 32)
    stack = [Layer("base", base, "overwrite")]
    both = (base != U) & (top != U)
    graded = both & (base <= 252) & (top <= 252)
    mx = combine_layers([*stack, Layer("top", top, "maximum")], base.shape)
    add = combine_layers([*stack, Layer("top", top, "add")], base.shape)
    over = combine_layers([*stack, Layer("top", top, "overwrite")], base.shape)
    # no opinion leaves the master alone; an unknown master takes the layer
    for out in (mx, add, over):
        np.testing.assert_array_equal(out[top == U], base[top == U])
        np.testing.assert_array_equal(out[(base == U) & (top != U)], top[(base == U) & (top != U)])
    np.testing.assert_array_equal(mx[both], np.maximum(base, top)[both])
    np.testing.assert_array_equal(over[top != U], top[top != U])
    expected = np.minimum(base.astype(int) + top, 252)
    np.testing.assert_array_equal(add[graded], expected[graded])
    # adding never lowers anything, and obstacles stay obstacles
    assert (add[both] >= np.maximum(base, top)[both]).all()
