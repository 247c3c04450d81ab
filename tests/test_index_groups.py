"""snoop.problem.IndexGroups: the reductions over test units that the screening makes
for every run (unit maxima of correlations, of test ratios). The fast path for groups
of one size (the x, y of image points) must give exactly reduceat's numbers, along
either axis, and the general path must handle empty and uneven groups."""
import numpy as np
import pytest

from snoop.problem import IndexGroups


def _reduceat(values, groups, ufunc, empty, axis):
    """The reference: one reduction per group, empty groups ``empty``."""
    values = np.moveaxis(np.asarray(values, float), axis, -1)
    out = np.full(values.shape[:-1] + (len(groups),), empty)
    for g in range(len(groups)):
        lo, hi = groups.start[g], groups.start[g + 1]
        if hi > lo:
            out[..., g] = ufunc.reduce(values[..., lo:hi], axis=-1)
    return np.moveaxis(out, -1, axis)


@pytest.mark.parametrize("size", [1, 2, 3, 7])
@pytest.mark.parametrize("ufunc", [np.maximum, np.minimum])
def test_groups_of_one_size_reduce_exactly_as_reduceat(size, ufunc):
    rng = np.random.default_rng(size)
    n_groups, k = 301, 5
    groups = IndexGroups(np.arange(n_groups * size), np.arange(0, n_groups * size + 1, size))
    assert groups.common_size() == size and groups.identity_of(n_groups * size)
    values = rng.normal(size=(n_groups * size, k))
    values[3, 1] = np.nan                              # propagates, whatever the order
    for axis, v in ((0, values), (-1, values.T.copy()), (0, values[:, 0].copy())):
        got = groups.reduce(v, ufunc, 0.0, axis=axis)
        want = _reduceat(v, groups, ufunc, 0.0, axis)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(got, ufunc.reduceat(v, groups.start[:-1], axis=axis))


def test_uneven_and_empty_groups_take_the_general_path():
    rng = np.random.default_rng(4)
    groups = IndexGroups.from_lists([[4, 0], [], [2], [1, 3, 5], []])
    assert groups.common_size() == 0 and not groups.identity_of(6)
    values = rng.normal(size=(6, 3))
    gathered = groups.gather(values, axis=0)
    np.testing.assert_array_equal(gathered, values[groups.flat])
    got = groups.reduce(gathered, np.maximum, -1.0, axis=0)
    np.testing.assert_array_equal(got, _reduceat(gathered, groups, np.maximum, -1.0, 0))
    sums = groups.reduce(gathered, np.add, -1.0, axis=0)      # the order of a sum may differ in the last bit
    np.testing.assert_allclose(sums, _reduceat(gathered, groups, np.add, -1.0, 0), rtol=1e-15, atol=1e-15)
    assert np.all(got[[1, 4]] == -1.0) and np.all(sums[[1, 4]] == -1.0)


def test_gather_returns_the_array_itself_when_the_groups_are_in_order():
    groups = IndexGroups(np.arange(6), np.array([0, 2, 4, 6]))
    values = np.arange(12.0).reshape(6, 2)
    assert groups.gather(values, axis=0) is values
    assert not groups.identity_of(5)                  # in order, but not of that length
