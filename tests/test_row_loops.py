"""Tests of collector_model.model.row_loops: a grid's loops one row at a time, the same results to the last bit."""

import numpy as np
import pytest

from collector_model.model import simulation
from collector_model.model.row_loops import MIN_ROW_POINTS, row_loop_property, row_loops
from collector_model.model.simulation import simulate


def test_row_loops_buffer_one_row_and_restore_numpy_s_default():
    default = np.getbufsize()
    with row_loops((1001, 1001)):
        assert np.getbufsize() == 1008  # the row rounded up to a multiple of 16, as numpy asks
    assert np.getbufsize() == default
    with pytest.raises(ZeroDivisionError), row_loops((3, 4000)):
        assert np.getbufsize() == 4000
        raise ZeroDivisionError
    assert np.getbufsize() == default


@pytest.mark.parametrize("shape", [(), (5000,), (10, MIN_ROW_POINTS - 1), (3, 100_000)],
                         ids=["scalar", "vector", "short rows", "rows longer than the buffer"])
def test_row_loops_leave_numpy_s_buffers_where_rows_do_not_gain(shape):
    with row_loops(shape):
        assert np.getbufsize() == 8192


def test_a_broadcast_chain_gives_the_same_bits_in_row_loops():
    rng = np.random.default_rng(0)
    col, row = rng.uniform(0.5, 2.0, (700, 1)), rng.uniform(0.0, 1.0, (1, 999))

    def chain():
        p = col * row
        p += col
        over = p > 1.5 * col
        p *= col
        p += 0.25
        return p, over
    p, over = chain()
    with row_loops(p.shape):
        p_rows, over_rows = chain()
    assert np.array_equal(p, p_rows) and np.array_equal(over, over_rows)
    assert p[3, 7] == (col[3, 0] * row[0, 7] + col[3, 0]) * col[3, 0] + 0.25


def test_row_loop_property_computes_once_in_row_loops():
    class Result:
        shape = (2, 2 * MIN_ROW_POINTS)
        calls = 0

        @row_loop_property
        def bufsize_seen(self):
            Result.calls += 1
            return np.getbufsize()

    r = Result()
    assert r.bufsize_seen == 2 * MIN_ROW_POINTS and r.bufsize_seen == 2 * MIN_ROW_POINTS
    assert Result.calls == 1 and np.getbufsize() == 8192
    assert isinstance(Result.bufsize_seen, row_loop_property)


def test_a_map_in_row_loops_is_its_points_simulated_one_by_one(cal):
    # rows of 401 points run in row loops; the same points as one flat vector (no rows) do not
    n, x = np.array([900.0, 1750.0, 2600.0, 2900.0])[:, None], np.linspace(-0.1, 1.1, 401)[None, :]
    heavy = simulation.Scenario(sprocket_torque_scale=4.0)
    grid = simulate(n, x, cal, heavy)
    nn, xx = np.broadcast_arrays(n, x)
    flat = simulate(nn.ravel(), xx.ravel(), cal, heavy)
    assert set(np.unique(grid.infeasible_reason)) == {simulation.FEASIBLE, simulation.OVER_FULL_LOAD,
                                                     simulation.OUTSIDE_SPEED_RANGE, simulation.OUTSIDE_DISPLACEMENT_RANGE}
    for name in simulation.QUANTITIES:
        assert np.array_equal(np.ravel(getattr(grid, name)), getattr(flat, name), equal_nan=True), name
