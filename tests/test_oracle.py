"""The exact next-node oracle: optimal sets against brute force, Lemma 1 walks, fresh instances, scores."""

from __future__ import annotations

import math

import networkx as nx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mustpass
from mustpass.data import DatasetError
from mustpass.data.oracle import (
    Oracle,
    cost_to_go,
    fresh_instances,
    instance_key,
    lemma_samples,
    optimal_next,
    rule_nearest_mandatory,
    rule_towards_end,
    score_ordering,
)
from mustpass.scenarios import scenario

import _oracle
from _instances import random_case


def brute_opt(G, s, d, M) -> float:
    """The optimum by the independent oracle (``inf``: no walk)."""
    return _oracle.optimum(G, s, d, M)


def brute_next(G, s, d, M) -> list:
    """Every out-neighbour v with w(s, v) + OPT(v, d, M - {s, v}) = OPT(s, d, M), by the
    independent oracle (nothing of mustpass: not the brute solver either)."""
    return _oracle.optimal_next(G, s, d, M)


@pytest.mark.parametrize("seed", range(120))
def test_optimal_next_matches_brute_force(seed):
    G, s, d, M = random_case(seed)
    assert optimal_next(G, s, d, M) == brute_next(G, s, d, M)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6))
def test_optimal_next_hypothesis(seed):
    G, s, d, M = random_case(seed)
    o = Oracle(G)
    assert optimal_next(o, s, d, M) == brute_next(G, s, d, M)
    # the DP's cost to go is the exact optimum from any node
    ctg = cost_to_go(o, d, M)
    for u in list(G.nodes)[:4]:
        rest = [m for m in M if m != u]
        exact = brute_opt(G, u, d, rest) if not (u == d and not [m for m in rest if m != d]) else 0.0
        got = ctg.value(o.index(u), ctg.mask([o.index(m) for m in rest]))
        assert (math.isinf(got) and math.isinf(exact)) or math.isclose(got, exact, rel_tol=1e-9, abs_tol=1e-9)


def test_conventions_on_a_hand_made_graph():
    G = nx.Graph()
    G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 1), ("b", "d", 1), ("s", "d", 5),
                               ("d", "z", 0)])
    assert optimal_next(G, "s", "d", []) == ["a", "b"]
    assert optimal_next(G, "s", "d", ["s", "d"]) == ["a", "b"]  # s visited, d visited at the end
    assert optimal_next(G, "s", "d", ["b"]) == ["b"]
    assert optimal_next(G, "d", "d", []) == [] == optimal_next(G, "d", "d", ["d"])  # walk done
    assert optimal_next(G, "d", "d", ["a"]) == ["a", "z"]  # z: a zero-weight detour ties
    assert optimal_next(G, "a", "d", []) == ["d"]  # the next node is the end itself
    assert optimal_next(G, "z", "d", []) == ["d"]  # zero-weight edge
    D = nx.DiGraph()
    D.add_weighted_edges_from([("s", "t", 1), ("t", "d", 1), ("d", "s", 1)])
    assert optimal_next(D, "t", "d", ["s"]) == ["d"]  # out-neighbours only: back to s through d
    D.remove_edge("d", "s")
    assert optimal_next(D, "t", "d", ["s"]) == []  # infeasible
    with pytest.raises(mustpass.MustpassError):
        optimal_next(G, "nowhere", "d", [])


def test_zero_weight_cycles_terminate():
    G = nx.Graph()
    G.add_weighted_edges_from([("s", "a", 0), ("a", "b", 0), ("b", "s", 0), ("b", "d", 1), ("a", "m", 0)])
    out = list(lemma_samples(G, "s", "d", ["m"]))
    assert out[-1].target == "d" and all(x.target in x.optimal for x in out)
    assert len(out) < 10


@pytest.mark.parametrize("seed", range(40))
def test_lemma_samples_targets_are_optimal(seed):
    G, s, d, M = random_case(seed)
    if not math.isfinite(brute_opt(G, s, d, M)):
        with pytest.raises(DatasetError):
            list(lemma_samples(G, s, d, M))
        return
    samples = list(lemma_samples(G, s, d, M))
    nodes = {str(v): v for v in G.nodes}
    walk = [samples[0].start] + [x.target for x in samples] if samples else [str(s)]
    assert walk[0] == str(s) and walk[-1] == str(d)
    cost = sum(G[nodes[a]][nodes[b]]["weight"] for a, b in zip(walk, walk[1:]))
    assert math.isclose(cost, brute_opt(G, s, d, M), rel_tol=1e-9, abs_tol=1e-9)
    for i, x in enumerate(samples):
        assert x.depth == i and x.target in x.optimal
        assert list(x.optimal) == [str(v) for v in brute_next(G, nodes[x.start], d, [nodes[m] for m in x.mandatory])]
    # the same samples for the walk given as a path
    again = list(lemma_samples(G, s, d, M, path=[nodes[v] for v in walk]))
    assert again == samples


def test_lemma_samples_follow_lemma_split():
    from mustpass.data import lemma_split

    G = scenario("maneuver")
    sol = mustpass.solve(G, "0", "14", ["3", "7", "9"], solver="dp")
    ours = list(lemma_samples(G, "0", "14", ["3", "7", "9"], path=sol.path))
    theirs = lemma_split(sol.path, ["3", "7", "9"])
    assert [(x.start, x.end, x.mandatory, x.target) for x in ours] == \
        [(x.start, x.end, x.mandatory, x.target) for x in theirs]
    with pytest.raises(DatasetError, match="not optimal"):
        list(lemma_samples(G, "0", "14", ["3"], path=["0", *G.neighbors("0")][:2] + sol.path[1:]))


def test_fresh_instances_are_distinct_and_avoid_exclude():
    G = scenario("maneuver")
    a = fresh_instances(G, 200, "longest", (1, 4), seed=3)
    keys = [x.key for x in a]
    assert len(set(keys)) == 200
    assert all(1 <= x.cardinality <= 4 and x.target in x.optimal for x in a)
    assert all(x.start not in x.mandatory and x.end not in x.mandatory for x in a)
    from mustpass.data import kept_pairs

    longest = {(s, d) for s, d, _ in kept_pairs(G, 0.9)}
    assert {(x.start, x.end) for x in a} <= longest
    exclude = set(keys[:100])
    b = fresh_instances(G, 150, "longest", (1, 4), seed=3, exclude=exclude)
    assert not exclude & {x.key for x in b}
    assert [x.key for x in b[:100]] == keys[100:]  # skipping does not change the stream
    alls = fresh_instances(G, 300, "all", (1, 2), seed=0)
    assert len({(x.start, x.end) for x in alls}) > len(longest)
    with pytest.raises(DatasetError, match="pairs"):
        fresh_instances(G, 1, "some")


def test_fresh_instances_children_flag():
    G = scenario("maneuver")
    a = fresh_instances(G, 30, "longest", (2, 3), seed=1)
    children = set()
    for x in a:
        children |= {c.key for c in lemma_samples(G, x.start, x.end, x.mandatory)}
    b = fresh_instances(G, 30, "longest", (2, 3), seed=1, exclude=children - {x.key for x in a[:5]},
                        children=True)
    assert all(x.key not in children or x.key in {y.key for y in a[:5]} for x in b)


def test_instance_key_matches_sample_key():
    from mustpass.data import Sample

    assert instance_key(1, 2, [3, 4]) == Sample("1", "2", ("4", "3"), "x").key


def test_scores_of_the_rules_on_a_hand_made_graph():
    #   s --1-- a --1-- d        m hangs off b; nearest mandatory is m (through b)
    #   |               |
    #   2               1
    #   b --1-- m ------+ (m-d 4)
    G = nx.Graph()
    G.add_weighted_edges_from([("s", "a", 1), ("a", "d", 1), ("s", "b", 2), ("b", "m", 1), ("m", "d", 4)])
    o = Oracle(G)
    inst = next(lemma_samples(o, "s", "d", ["m"]))
    assert inst.optimal == ("b",)
    near, end = rule_nearest_mandatory(o), rule_towards_end(o)
    assert list(near(inst)) == ["b", "a"]
    assert list(end(inst)) == ["a", "b"]
    free = next(lemma_samples(o, "s", "d", []))
    assert list(near(free)) == ["a", "b"]  # nothing left: towards d
    r = score_ordering(near, [inst, free])
    assert r["count"] == 2 and r["top1"] == 1.0 and r["top3"] == 1.0 and r["label"] == 1.0
    assert r["chance"] == 0.5  # one optimal neighbour of two, twice
    assert r["top1_by_cardinality"] == {"0": {"count": 1, "top1": 1.0}, "1": {"count": 1, "top1": 1.0}}
    r = score_ordering(end, [inst, free])
    assert r["top1"] == 0.5 and r["top3"] == 1.0
    assert r["top1_by_cardinality"]["1"]["top1"] == 0.0
    assert math.isnan(score_ordering(end, [])["top1"])


def test_rule_scores_on_maneuver_are_shares():
    G = scenario("maneuver")
    o = Oracle(G)
    inst = fresh_instances(o, 100, "longest", (1, 10), seed=0)
    for rule in (rule_nearest_mandatory(o), rule_towards_end(o)):
        r = score_ordering(rule, inst)
        assert r["count"] == 100
        assert 0.0 <= r["top1"] <= r["top3"] <= 1.0 and 0.0 <= r["label"] <= r["top1"]
        assert sum(v["count"] for v in r["top1_by_cardinality"].values()) == 100
