import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from swarm.core.graph import (
    chain_graph,
    complete_graph,
    connected_components,
    edge_graph,
    is_connected,
    laplacian,
    range_graph,
    ring_graph,
)


def test_fixed_graphs() -> None:
    assert chain_graph(3).sum() == 4 and ring_graph(4).sum() == 8 and complete_graph(4).sum() == 12
    assert connected_components(edge_graph(5, [(0, 1), (3, 4)])) == [[0, 1], [2], [3, 4]]
    assert is_connected(ring_graph(5)) and not is_connected(edge_graph(3, [(0, 1)]))


def test_laplacian_rows_sum_to_zero_and_count_components() -> None:
    w = edge_graph(6, [(0, 1), (1, 2), (3, 4)]) * 2.5
    lap = laplacian(w)
    np.testing.assert_allclose(lap.sum(axis=1), 0)
    assert np.sum(np.abs(np.linalg.eigvalsh(lap)) < 1e-9) == 3  # zero eigenvalues = components


@given(arrays(float, (6, 2), elements=st.floats(-3, 3)), arrays(float, (6, 2), elements=st.floats(-0.3, 0.3)))
def test_range_graph_is_symmetric_with_hysteresis(p0: np.ndarray, step: np.ndarray) -> None:
    a0 = range_graph(p0, 1.5, 0.2)
    a1 = range_graph(p0 + step, 1.5, 0.2, previous=a0)
    for a in (a0, a1):
        assert np.array_equal(a, a.T) and not a.diagonal().any()
    d1 = np.linalg.norm((p0 + step)[:, None] - (p0 + step)[None], axis=-1)
    kept = a0 & a1
    assert np.all(d1[kept] <= 1.7)
    assert np.all(a1[(d1 < 1.5) & ~np.eye(6, dtype=bool)])  # every close pair is an edge
    assert not np.any(a1[d1 > 1.7])  # beyond the band every edge is gone
    assert not np.any(a1 & ~a0 & (d1 >= 1.5))  # a new edge needs d < R


def test_the_large_graph_paths_give_what_the_small_ones_do() -> None:
    """connected_components (scipy above 64 robots), edge_events and lyapunov_on_edges (the live
    metrics of a thousand robots) against their dense definitions."""
    from swarm.core.graph import connected_components, edge_events
    from swarm.core.laws import LawConfig
    from swarm.core.metrics import lyapunov, lyapunov_on_edges

    rng = np.random.default_rng(7)
    n = 120
    a = rng.random((n, n)) < 0.02
    a = a | a.T
    np.fill_diagonal(a, False)
    b = a.copy()
    b[3, 5] = b[5, 3] = not a[3, 5]
    comps = connected_components(a)
    assert sorted(k for c in comps for k in c) == list(range(n))
    for c in comps:  # each is closed under the edges and connected: a BFS from its first robot finds it
        seen, stack = {c[0]}, [c[0]]
        while stack:
            k = stack.pop()
            for j in np.flatnonzero(a[k]).tolist():
                assert j in c
                if j not in seen:
                    seen.add(j)
                    stack.append(j)
        assert seen == set(c) and c == sorted(c)
    assert [c[0] for c in comps] == sorted(c[0] for c in comps)
    kind = "edge-added" if b[3, 5] else "edge-removed"
    assert edge_events(1.0, a, b) == [{"t": 1.0, "kind": kind, "agents": [4, 6]}]
    e, th = rng.normal(size=(n, 2)), rng.normal(size=n)
    c_e, pair = rng.random((n, 2)), rng.random((n, n, 2))
    pair = (pair + pair.transpose(1, 0, 2)) / 2
    i, j = np.nonzero(a)
    law = LawConfig()
    dense = float(lyapunov(law, e, th, c_e, pair * a[..., None]))
    assert lyapunov_on_edges(law, e, th, c_e, i, j, pair[i, j]) == pytest.approx(dense, rel=1e-12)


@pytest.mark.parametrize("n", [1, 3, 7, 13, 64, 301])
def test_the_sparse_edge_scan_equals_the_dense_one(n: int) -> None:
    """true_pairs / mutual_pairs / pair_events (the supervisor's per-tick path at N = 1000) give
    np.nonzero's pairs, mutual()'s edges and edge_events' events, in the same order."""
    from swarm.core.graph import edge_events, edge_list, mutual, mutual_pairs, pair_events, true_pairs

    rng = np.random.default_rng(n)
    for density in (0.0, 0.02, 0.3, 1.0):
        a, b = rng.random((n, n)) < density, rng.random((n, n)) < density
        i, j = np.nonzero(a)
        got_i, got_j = true_pairs(a)
        assert got_i.tolist() == i.tolist() and got_j.tolist() == j.tolist()
        assert mutual_pairs(a) == set(edge_list(mutual(a)))
        assert pair_events(2.0, mutual_pairs(a), mutual_pairs(b)) == edge_events(2.0, mutual(a), mutual(b))
        assert pair_events(0.0, None, mutual_pairs(b)) == edge_events(0.0, None, mutual(b))
