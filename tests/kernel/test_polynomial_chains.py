"""The root searches read a polynomial's value and slope (or slope and curvature) from one loop:
the same two Horner chains as ``poly_value``, ``poly_slope`` and ``poly_curvature`` each, to the bit."""
import numpy as np

from rocksweep.kernel import polynomial


def test_the_joint_chains_are_the_single_ones_to_the_bit():
    rng = np.random.default_rng(21)
    for degree in range(0, 31):
        for _ in range(300):
            poly = rng.standard_normal((3, degree + 1)) * np.exp(rng.uniform(-30.0, 5.0, (3, degree + 1)))
            i = int(rng.integers(0, 3))
            x = float(rng.uniform(-0.2, 1.3))
            value, slope = polynomial.value_and_slope(poly, i, x)
            assert value == polynomial.poly_value(poly, i, x)
            assert slope == polynomial.poly_slope(poly, i, x)
            slope2, curvature = polynomial.slope_and_curvature(poly, i, x)
            assert slope2 == polynomial.poly_slope(poly, i, x)
            assert curvature == polynomial.poly_curvature(poly, i, x)


def test_the_joint_chains_are_the_derivatives():
    """And what they are: the value, slope and curvature of a polynomial known in closed form."""
    poly = np.array([[2.0, -3.0, 0.5, 4.0]])  # 2 - 3x + x^2/2 + 4x^3
    value, slope = polynomial.value_and_slope(poly, 0, 0.5)
    assert value == 2.0 - 1.5 + 0.125 + 0.5 and slope == -3.0 + 0.5 + 3.0
    slope, curvature = polynomial.slope_and_curvature(poly, 0, 0.5)
    assert slope == 0.5 and curvature == 1.0 + 12.0
