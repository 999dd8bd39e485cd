"""Learning from people as they are: the person-like annotator, metres features, the robust belief."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from backend.learning import SamplingBelief, make_candidates
from backend.learning.config import LearnerConfig, UserModelConfig
from backend.learning.optimizer import select_query
from backend.learning.person import (
    PersonLikeAnnotator,
    PersonNoise,
    choice_probabilities,
    relative_difference,
)
from backend.planning import build_costmap, plan_cells, travel_cost
from backend.planning.costmap import metres_cost
from backend.planning.costs import ratio_costs, thesis_metres_weights
from backend.planning.features import (
    cell_combination,
    feature_names,
    features_matrix,
    identifiability,
    step_metres,
)
from backend.sight import visibility
from backend.world import World

# ---------------------------------------------------------------------- the person


def test_relative_difference_exact_cases() -> None:
    assert relative_difference(100.0, 102.0) == pytest.approx(0.02)
    assert relative_difference(102.0, 100.0) == pytest.approx(-0.02)
    assert relative_difference(50.0, 50.0) == 0.0
    assert relative_difference(10.0, np.inf) == np.inf
    with pytest.raises(ValueError, match="positive"):
        relative_difference(0.0, 1.0)


def test_choice_probabilities_follow_the_definition() -> None:
    noise = PersonNoise(steepness=25.0, lapse=0.1, threshold=0.02, skip=0.2)
    # Below the threshold: "equal" unless a random click (or a skip).
    p = choice_probabilities(0.01, noise)
    assert p == pytest.approx({"a": 0.8 * 0.05, "b": 0.8 * 0.05, "equal": 0.8 * 0.9, "skip": 0.2})
    # Above it: logistic in k r, mixed with the lapse.
    r = 0.1
    logistic = 1.0 / (1.0 + np.exp(-25.0 * r))
    p = choice_probabilities(r, noise)
    assert p["a"] == pytest.approx(0.8 * (0.05 + 0.9 * logistic))
    assert p["b"] == pytest.approx(0.8 * (0.05 + 0.9 * (1 - logistic)))
    assert p["equal"] == 0.0
    assert sum(p.values()) == pytest.approx(1.0)
    # A negative difference favours B symmetrically.
    assert choice_probabilities(-r, noise)["b"] == pytest.approx(p["a"])


def test_person_judges_the_planners_path_cost_and_answers_with_those_frequencies() -> None:
    cost = np.array([[1.0, 1.0, 1.0, 1.0], [3.0, 3.0, 3.0, 3.0]])
    a = [[0, 0], [0, 1], [0, 2], [0, 3]]
    b = [[1, 0], [1, 1], [1, 2], [1, 3]]
    person = PersonLikeAnnotator(cost, resolution=2.0, noise=PersonNoise(lapse=0.2), seed=3)
    # Three 2 m steps on cells of cost 1, and of cost 3: 6 and 18.
    assert person.path_cost(a) == pytest.approx(6.0)
    assert person.path_cost(b) == pytest.approx(18.0)
    assert person.relative(a, b) == pytest.approx(2.0)
    answers = [person.answer(a, b) for _ in range(2000)]
    # P(b) is half the lapse: a clear pair is lost only to random clicks.
    assert answers.count("b") / 2000 == pytest.approx(0.1, abs=0.03)
    assert "equal" not in answers
    again = PersonLikeAnnotator(cost, resolution=2.0, noise=PersonNoise(lapse=0.2), seed=3)
    assert [again.answer(a, b) for _ in range(2000)] == answers


def test_myopia_weighs_the_start_of_a_path_more() -> None:
    cost = np.array([[1.0, 1.0, 3.0]])
    path = [[0, 0], [0, 1], [0, 2]]
    plain = PersonLikeAnnotator(cost, noise=PersonNoise(myopia=0.0))
    myopic = PersonLikeAnnotator(cost, noise=PersonNoise(myopia=0.5))
    # Metres per cell 0.5, 1, 0.5 at fractions 0.125, 0.5, 0.875 of the length.
    assert plain.path_cost(path) == pytest.approx(0.5 + 1.0 + 1.5)
    expected = 0.5 * (1 - 0.5 * 0.125) + 1.0 * (1 - 0.25) + 0.5 * 3 * (1 - 0.5 * 0.875)
    assert myopic.path_cost(path) == pytest.approx(expected)


def test_response_times_follow_a_drift_diffusion_model() -> None:
    cost = np.ones((1, 40))
    cost[0, 20:] = 1.01
    person = PersonLikeAnnotator(cost, noise=PersonNoise(lapse=0.0, threshold=0.0), seed=0)
    short = [[0, c] for c in range(0, 10)]
    long = [[0, c] for c in range(0, 30)]
    close = [[0, c] for c in range(0, 10)]
    near = [[0, c] for c in range(1, 11)]  # the same length, on the same cost
    clear_t = [person.respond(short, long)[1] for _ in range(200)]
    close_t = [person.respond(close, near)[1] for _ in range(200)]
    assert min(clear_t + close_t) >= person.noise.non_decision_s
    # Clear pairs are answered fast, close calls slowly (mean a^2 / 4 = 0.56 s of deciding).
    assert np.mean(clear_t) < np.mean(close_t)
    assert np.mean(close_t) - person.noise.non_decision_s == pytest.approx(0.5625, rel=0.2)


def test_noise_is_validated() -> None:
    with pytest.raises(ValueError, match="lapse"):
        PersonNoise(lapse=1.5)
    with pytest.raises(ValueError, match="positive"):
        PersonLikeAnnotator(np.zeros((2, 2)))


# ---------------------------------------------------------------------- metres features


def test_metres_features_are_exactly_the_planners_path_cost(
    make_flat_world: Callable[..., World],
) -> None:
    groups = {"grass": ("grass",), "sand": ("sand",), "tree": ("tree",), "road": ("road",)}
    world = make_flat_world(
        6,
        7,
        cells={
            "sand": [(1, 1), (1, 2), (2, 2)],
            "tree": [(3, 3), (4, 4)],
            "rock": [(0, 5), (1, 5)],
        },
        groups=groups,
    )  # rock is in no group: "ungrouped"
    names = feature_names(world, mode="traversability", kind="metres")
    assert names[-1] == "ungrouped"
    per_metre = np.linspace(1.0, 3.0, len(names))
    cost = cell_combination(world, "traversability", None, per_metre)
    # The cheapest path of the grid and two others: metres . costs is the planner's cost.
    cells, planned = plan_cells(cost, (0, 0), (5, 6), resolution=world.resolution)
    paths = [cells, [[0, 0], [1, 1], [2, 2], [3, 3], [4, 4], [5, 5], [5, 6]]]
    for path in paths:
        m = features_matrix(world, [path], "traversability", kind="metres")[0]
        rc = np.asarray(path)
        direct = float(step_metres(rc, world.resolution) @ cost[rc[:, 0], rc[:, 1]])
        assert m @ per_metre == pytest.approx(direct, rel=1e-12)
        assert m.sum() == pytest.approx(step_metres(rc, world.resolution).sum())
    m0 = features_matrix(world, [cells], "traversability", kind="metres")[0]
    assert m0 @ per_metre == pytest.approx(planned, rel=1e-12)


def test_metres_costmap_charges_paths_in_proportion_to_the_weights(
    make_flat_world: Callable[..., World],
) -> None:
    world = make_flat_world(5, 8, cells={"sand": [(2, c) for c in range(8)]})
    w = -np.array([1.0, 2.5, 1.5, 2.0, 2.2, 1.2, 1.4, 2.0])[: world.n_groups + 1]
    costmap = build_costmap(world, traversability=w, features="metres", context="traverse")
    per_metre = travel_cost(costmap.layer("context").values)
    expected = cell_combination(world, "traversability", None, 1 + 2 * ratio_costs(w))
    # Nav2's 0..252 values round costs to 1/126 of a metre's extra cost.
    assert per_metre == pytest.approx(expected, abs=1.0 / 126)
    # The thesis costmap of group weights is the metres costmap of their metres weights.
    thesis_w = np.linspace(-1.0, 1.0, world.n_groups)
    a = build_costmap(world, traversability=thesis_w)
    b = build_costmap(
        world, traversability=thesis_metres_weights(world, thesis_w), features="metres"
    )
    assert np.array_equal(a.values, b.values)


def test_relief_conceals_and_the_concealment_shares_sum_to_one(
    make_flat_world: Callable[..., World],
) -> None:
    world = make_flat_world(9, 9, cells={"building": [(8, 1)]}, heights={"building": 5.0})
    elevation = np.zeros(world.shape, np.float32)
    elevation[:, 6] = 4.0  # a ridge: the cells behind it are hidden by the ground alone
    world = world.replace(elevation=elevation)
    vis = visibility(world, world.grid.cell_to_world(4, 0), exclusion_radius=0.0)
    names = feature_names(world, mode="concealment", kind="metres")
    assert names[-2:] == ("relief", "exposed")
    rows, cols = np.indices(world.shape)
    from backend.planning.features import cell_shares

    shares = cell_shares(world, "concealment", vis, rows.ravel(), cols.ravel())
    assert shares.sum(axis=1) == pytest.approx(1.0)
    behind = np.ravel_multi_index((4, 8), world.shape)
    assert not vis.visible[4, 8] and shares[behind, -2] == 1.0  # hidden by relief
    # Today's gamma credits the ridge's grass, a poor concealer: it costs as exposed.
    hides = np.ones(world.n_groups)
    hides[world.group_names.index("grass")] = 0.0
    assert vis.gamma[4, 8, world.group_names.index("grass")] == 1
    thesis = build_costmap(world, concealment=hides, gamma=vis.gamma)
    w = np.append(-np.ones(world.n_groups + 1), -3.0)
    metres = build_costmap(world, concealment=w, gamma=vis, features="metres")
    assert thesis.layer("context").values[4, 8] == 252
    assert metres.layer("context").values[4, 8] == 0
    with pytest.raises(ValueError, match="Visibility"):
        metres_cost(world, "concealment", w, vis.gamma)


def test_identifiability_reports_what_the_candidates_cannot_tell_apart() -> None:
    phi = np.array([[10.0, 0.0, 5.0, 0.0], [0.0, 10.0, 5.0, 0.0], [5.0, 5.0, 5.0, 0.0]])
    report = identifiability(phi, ["road", "grass", "sand", "water"])
    assert report["uninformed_names"] == ["sand", "water"]
    assert report["rank"] == 1 and report["unidentified"] == 3


def test_candidates_cover_the_groups_or_say_which_they_cannot(demo_world_64: World) -> None:
    world = demo_world_64
    cand = make_candidates(
        world, (8.5, 8.5), (55.5, 55.5), k=8, seed=0, features="metres", cover_groups=True
    )
    crossed = {
        world.group_names[g] for g in np.nonzero(cand.features[:, : world.n_groups].max(0) > 0)[0]
    }
    assert cand.kind == "metres" and cand.feature_names[-1] == "ungrouped"
    assert not crossed & set(cand.uncovered)
    plain = make_candidates(world, (8.5, 8.5), (55.5, 55.5), k=8, seed=0)
    plain_crossed = {
        g for g, v in zip(world.group_names, plain.features.max(0), strict=True) if v > 0
    }
    assert plain_crossed <= crossed | set(cand.uncovered)
    assert len(crossed) >= len(plain_crossed)


# ---------------------------------------------------------------------- the robust belief


def _relative_answers(
    phi: np.ndarray, true: np.ndarray, n: int, flip: float, rng: np.random.Generator
) -> list[tuple[int, int, str]]:
    out = []
    cost = -(phi @ true)
    for _ in range(n):
        i, j = (int(x) for x in rng.choice(len(phi), 2, replace=False))
        choice = "a" if cost[i] < cost[j] else "b"
        if rng.random() < flip:
            choice = "b" if choice == "a" else "a"
        out.append((i, j, choice))
    return out


def test_a_lapse_in_the_data_no_longer_drags_the_mean_far() -> None:
    rng = np.random.default_rng(0)
    phi = rng.uniform(0.0, 60.0, (40, 5))
    true = -np.array([1.0, 1.4, 2.2, 2.8, 1.8])
    answers = _relative_answers(phi, true, 60, 0.1, rng)
    robust = SamplingBelief(5, seed=1, relative=True, lapse=0.1, beta=20.0, delta=0.0)
    naive = SamplingBelief(5, seed=1, relative=True, lapse=0.0, beta=20.0, delta=0.0)
    unit = true / np.linalg.norm(true)
    cos_robust = float(robust.update(phi, answers).mean @ unit)
    cos_naive = float(naive.update(phi, answers).mean @ unit)
    assert cos_robust >= 0.99
    assert cos_robust > cos_naive


def test_relative_belief_keeps_costs_positive_and_infers_rationality() -> None:
    rng = np.random.default_rng(2)
    phi = rng.uniform(0.0, 60.0, (30, 4))
    true = -np.array([1.0, 2.0, 3.0, 1.5])
    answers = _relative_answers(phi, true, 40, 0.0, rng)
    b = LearnerConfig.default().belief(4, seed=0).update(phi, answers)
    assert (b.samples < 0).all()
    summary = b.summary(["a", "b", "c", "d"])
    assert summary["rationality"]["inferred"] and summary["rationality"]["beta"] > 0
    assert summary["lapse"] == pytest.approx(0.1) and summary["centred"] is False


def test_a_concealment_belief_can_say_a_metre_in_sight_costs_ten_hidden_ones() -> None:
    # A person who counts a metre in sight as ten hidden ones, whatever hides it: past the
    # six times traversability's prior allows. In concealment the belief says so, and the
    # ways of being hidden stay alike.
    rng = np.random.default_rng(5)
    phi = rng.uniform(0.0, 60.0, (40, 4))  # three ways of being hidden, then metres in sight
    true = -np.array([1.0, 1.0, 1.0, 10.0])
    answers = _relative_answers(phi, true, 80, 0.0, rng)
    cfg = LearnerConfig.default()

    def ratios(mode: str) -> np.ndarray:
        cost = -cfg.belief(4, seed=0, mode=mode).update(phi, answers).samples
        return np.median(cost / cost[:, :3].min(axis=1, keepdims=True), axis=0)

    conceal, traverse = ratios("concealment"), ratios("traversability")
    assert conceal[3] > 7.0, conceal
    assert traverse[3] <= 6.0, traverse
    assert conceal[:3].max() < 1.3, conceal


def test_relative_belief_is_deterministic_in_one_go_and_answer_by_answer() -> None:
    rng = np.random.default_rng(4)
    phi = rng.uniform(0.0, 50.0, (12, 4))
    answers = _relative_answers(phi, -np.array([1.0, 2.0, 1.5, 2.5]), 8, 0.1, rng)
    answers[3] = (answers[3][0], answers[3][1], "equal")
    times = [float(t) for t in rng.uniform(0.6, 3.0, len(answers))]
    config = LearnerConfig(user_model=UserModelConfig(response_time=True))
    one_go = config.belief(4, seed=7, n_samples=200).update(phi, answers, times)
    step = config.belief(4, seed=7, n_samples=200)
    for n in range(len(answers) + 1):
        step = step.update(phi, answers[:n], times[:n])
    assert np.array_equal(one_go.samples, step.samples)
    assert np.array_equal(one_go.delta_samples, step.delta_samples)
    other_times = config.belief(4, seed=7, n_samples=200).update(
        phi, answers, [2 * t for t in times]
    )
    assert not np.array_equal(one_go.samples, other_times.samples)


def test_easy_questions_avoid_pairs_the_samples_find_about_equal() -> None:
    phi = np.array([[100.0, 0.0], [0.0, 100.0], [100.5, 0.0], [0.0, 60.0]])
    belief = LearnerConfig.default().belief(2, seed=0, n_samples=400)
    belief = belief.update(phi, [(0, 3, "b"), (1, 3, "b")] * 3)
    pick = select_query(phi, belief, acquisition="easy_information")
    # Candidates 0 and 2 differ by 0.5 %: never worth a person's time while others remain.
    assert set(pick) != {0, 2}


def test_the_configuration_round_trips_and_names_bad_values() -> None:
    config = LearnerConfig.default()
    data = config.to_dict()
    assert data["features"] == "metres" and data["user_model"]["infer_beta"] is True
    assert LearnerConfig.from_dict(data) == config
    assert LearnerConfig.from_dict({}) == config
    assert LearnerConfig.thesis().to_dict()["acquisition"] == "mutual_information"
    with pytest.raises(ValueError, match="lapse must be in"):
        LearnerConfig.from_dict({"user_model": {"lapse": 1.5}})
    with pytest.raises(ValueError, match="Unknown learner setting"):
        LearnerConfig.from_dict({"colour": "red"})
    with pytest.raises(ValueError, match="acquisition must be one of"):
        LearnerConfig.from_dict({"acquisition": "oracle"})
    with pytest.raises(ValueError, match="batch_size"):
        LearnerConfig.from_dict({"batch_size": 3})
