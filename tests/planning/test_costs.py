"""Weights -> costs: normalisation, the traversability and concealment layers, travel cost."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from backend.planning import (
    COST_SCALE,
    NEUTRAL_COST,
    UNGROUPED_COST,
    concealment_cost,
    normalize_weights,
    to_nav2_values,
    travel_cost,
    traversability_cost,
    weight_vector,
)


def test_normalize_weights_min_max() -> None:
    assert normalize_weights([-1.0, 0.0, 3.0]).tolist() == [0.0, 0.25, 1.0]
    assert normalize_weights([5.0, 1.0]).tolist() == [1.0, 0.0]


def test_all_equal_weights_give_the_neutral_half() -> None:
    assert normalize_weights([2.0, 2.0, 2.0]).tolist() == [0.5, 0.5, 0.5]
    assert normalize_weights([7.0]).tolist() == [0.5]


@pytest.mark.parametrize("bad", [[], [1.0, np.nan], [np.inf, 0.0]])
def test_normalize_weights_refuses_empty_or_non_finite(bad) -> None:
    with pytest.raises(ValueError, match="weights|Weights"):
        normalize_weights(bad)


@given(
    arrays(np.float64, st.integers(2, 8), elements=st.floats(-1e3, 1e3)),
    st.floats(0.1, 10.0),
    st.floats(-100.0, 100.0),
)
def test_normalize_weights_is_monotone_and_affine_invariant(w, scale, shift) -> None:
    n = normalize_weights(w)
    assert ((n >= 0) & (n <= 1)).all()
    if np.ptp(w) > 1e-6:
        assert n.min() == 0.0 and n.max() == 1.0
        order = np.argsort(w, kind="stable")
        assert np.all(np.diff(n[order]) >= -1e-12)
        np.testing.assert_allclose(normalize_weights(w * scale + shift), n, atol=1e-7)


def test_weight_vector_accepts_a_mapping_or_an_array_in_group_order(
    make_flat_world, weights
) -> None:
    world = make_flat_world()
    v = weight_vector(world, weights)
    assert v.tolist() == [weights[g] for g in world.group_names]
    assert weight_vector(world, v).tolist() == v.tolist()


def test_weight_vector_names_what_is_wrong(make_flat_world, weights) -> None:
    world = make_flat_world()
    with pytest.raises(ValueError, match="'lava'"):
        weight_vector(world, {**weights, "lava": 1.0})
    with pytest.raises(ValueError, match="missing group.* road"):
        weight_vector(world, {k: v for k, v in weights.items() if k != "road"})
    with pytest.raises(ValueError, match="Expected 7 weights"):
        weight_vector(world, [1.0, 2.0])


def test_traversability_cost_is_one_minus_the_normalised_weight(make_flat_world, weights) -> None:
    world = make_flat_world(cells={"road": [(0, 0)], "water": [(0, 1)], "tree": [(0, 2)]})
    cost = traversability_cost(world, weights)
    assert cost.shape == (8, 8) and cost.dtype == np.float64
    assert cost[0, 0] == 0.0  # road: the best group
    assert cost[0, 1] == pytest.approx(1 - 0.4 / 2.0)  # water: (-0.6 + 1) / 2
    assert cost[0, 2] == pytest.approx(1 - 1.2 / 2.0)  # tree
    assert cost[5, 5] == pytest.approx(1 - 1.6 / 2.0)  # grass everywhere else


def test_ungrouped_cells_get_the_documented_neutral_cost(make_flat_world) -> None:
    groups = {"tree": ("tree",), "road": ("road",)}
    world = make_flat_world(cells={"road": [(0, 0)], "tree": [(0, 1)]}, groups=groups)
    cost = traversability_cost(world, {"tree": -1.0, "road": 1.0})
    assert cost[0, 0] == 0.0 and cost[0, 1] == 1.0
    assert cost[4, 4] == UNGROUPED_COST == 0.5  # grass is in no group


def test_traversability_cost_decreases_when_a_group_weight_rises(make_flat_world, weights) -> None:
    world = make_flat_world(cells={"sand": [(1, 1)]})
    before = traversability_cost(world, weights)[1, 1]
    after = traversability_cost(world, {**weights, "sand": 0.8})[1, 1]
    assert after < before


def test_concealment_cost_adds_hiding_groups_up_to_full_concealment(
    make_flat_world, weights
) -> None:
    world = make_flat_world(height=1, width=6)
    # normalised: building 0, water 0.2, tree 0.6, rock 0.6, sand 0.5, grass 0.8, road 1
    gamma = np.zeros((1, 6, 7), np.uint8)
    names = world.group_names
    gamma[0, 1, names.index("road")] = 1  # hidden by the best concealer
    gamma[0, 2, names.index("water")] = 1  # by a weak one
    gamma[0, 3, [names.index("water"), names.index("tree")]] = 1  # by two: 0.2 + 0.6
    gamma[0, 4, [names.index("tree"), names.index("grass")]] = 1  # 0.6 + 0.8 > 1
    gamma[0, 5, names.index("building")] = 1  # the worst concealer hides nothing
    cost = concealment_cost(world, gamma, weights)
    np.testing.assert_allclose(cost[0], [1.0, 0.0, 0.8, 0.2, 0.0, 1.0], atol=1e-12)


def test_concealment_cost_takes_expected_gamma(make_flat_world, weights) -> None:
    world = make_flat_world(height=1, width=2)
    gamma = np.zeros((1, 2, 7), np.float32)
    gamma[0, 1, world.group_names.index("road")] = 0.25
    cost = concealment_cost(world, gamma, weights)
    np.testing.assert_allclose(cost[0], [1.0, 0.75])


def test_concealment_cost_refuses_a_gamma_of_the_wrong_shape(make_flat_world, weights) -> None:
    world = make_flat_world()
    with pytest.raises(ValueError, match=r"\(H, W, G\) = \(8, 8, 7\)"):
        concealment_cost(world, np.zeros((8, 8, 3)), weights)


def test_costs_map_to_the_graded_nav2_range() -> None:
    assert to_nav2_values([0.0, 0.5, 1.0, 1.5, -1.0]).tolist() == [0, 126, 252, 252, 0]


def test_travel_cost_constants_and_impassable_values() -> None:
    got = travel_cost(np.array([[0, 126, 252, 253, 254, 255]], np.uint8))
    assert got[0, :3].tolist() == [
        NEUTRAL_COST,
        NEUTRAL_COST + COST_SCALE / 2,
        NEUTRAL_COST + COST_SCALE,
    ]
    assert np.isinf(got[0, 3:]).all()
    with pytest.raises(ValueError, match="0..255"):
        travel_cost(np.array([[0.5]]))
