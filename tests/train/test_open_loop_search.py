"""The open-loop search's choice of its result (``rcdpr_train.engines.open_loop``)."""

from __future__ import annotations

import numpy as np

from rcdpr_train.engines.open_loop import finalists


def test_the_start_is_always_a_finalist_beside_the_final_and_the_best_iteration() -> None:
    """A search whose scores walk it below its start can still return the start."""
    means = [np.zeros((2, 1, 2)), np.full((2, 1, 2), 0.1), np.full((2, 1, 2), 0.2)]
    final = np.full((2, 1, 2), 0.3)
    chosen = finalists(final, means, history=[-5.0, 7.0, 1.0])
    assert list(chosen) == ["final mean", "mean of iteration 1", "start"]
    assert [c[0, 0, 0] for c in chosen.values()] == [0.3, 0.1, 0.0]


def test_a_finalist_that_is_another_is_scored_once() -> None:
    """When the best-scoring iteration is the start, it is not scored twice."""
    means = [np.zeros((2, 1, 2)), np.full((2, 1, 2), 0.1)]
    chosen = finalists(np.full((2, 1, 2), 0.3), means, history=[4.0, -1.0])
    assert list(chosen) == ["final mean", "mean of iteration 0"]
    assert np.array_equal(chosen["mean of iteration 0"], means[0])
