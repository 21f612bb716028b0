"""Sieve series and size classes."""

import numpy as np
import pytest

from breakdem.model import SizeClasses, fourth_root2_series, representative_size, root2_series


def test_series():
    s = root2_series(32e-3, 1e-3)
    np.testing.assert_allclose(s, 32e-3 / np.sqrt(2) ** np.arange(11))     # 32 mm … 1 mm inclusive
    s4 = fourth_root2_series(31.5e-3, 1e-3)
    np.testing.assert_allclose(s4[1:] / s4[:-1], 2 ** -0.25)
    assert s4[-1] >= 1e-3 > s4[-1] * 2 ** -0.25
    with pytest.raises(ValueError):
        root2_series(1e-3, 2e-3)


def test_size_classes():
    assert representative_size(31.5e-3, 26.5e-3) == pytest.approx(28.892e-3, rel=1e-4)  # √(31.5·26.5) mm
    classes = SizeClasses([31.5e-3, 26.5e-3, 19e-3, 13.2e-3])
    assert len(classes) == 4                                   # three classes and the pan
    np.testing.assert_allclose(classes.representative_sizes, np.sqrt([31.5 * 26.5, 26.5 * 19, 19 * 13.2]) * 1e-3)
    np.testing.assert_array_equal(classes.class_of([30e-3, 26.5e-3, 20e-3, 13.2e-3, 1e-3]), [0, 1, 1, 3, 3])
    with pytest.raises(ValueError, match="decrease"):
        SizeClasses([1e-3, 2e-3])
