"""The scan's monotone shortcut (``contact.normal_is_monotone``, ``contact.ratio_is_monotone``): a
sub-interval of a force polynomial where N or |F|/N is proven monotone is not refined by Brent's
minimisation, and the scan records what the refining scan records, to the bit. Checked against the
scan with the shortcut switched off (its Python body with both proofs answering False), on random
step polynomials whose extremes lie at a step's end, as in free rocking at an impact."""
import numpy as np

from rocksweep.kernel import contact, polynomial

DEGREE = 13
DENSE = 4001


def _steep_forces(rng):
    """N and F with a strong slope on the step (an impact at its end, say): the coefficients fall
    like a Taylor step's, the linear ones dominate."""
    ratio = rng.uniform(0.05, 0.4)
    poly = rng.normal(size=(2, DEGREE + 1)) * ratio ** np.arange(DEGREE + 1)
    poly[0, 0] = rng.uniform(0.6, 1.5)
    poly[0, 1] = rng.choice([1.0, -1.0]) * rng.uniform(0.05, 0.5)
    poly[1, 0] = rng.choice([1.0, -1.0]) * rng.uniform(0.1, 0.5)
    poly[1, 1] = rng.uniform(-0.3, 0.3)
    return poly


def _scan_args(poly, x_hi, extremes):
    """The scan's arguments as the kernel passes them on a Taylor step's force series (h = 1: x is tau)."""
    return (poly, 0.0, 1.0, x_hi, 1.0, np.zeros(16), polynomial.curvature_bound(poly, 0, x_hi),
            polynomial.curvature_bound(poly, 1, x_hi), extremes, contact.FROM_FORCE_SERIES,
            contact.scan_workspace())


def test_the_monotone_shortcut_records_what_refinement_records(monkeypatch):
    rng = np.random.default_rng(23)
    cases = []
    for _ in range(400):
        poly = _steep_forces(rng)
        x_hi = rng.uniform(0.2, 1.0)
        x = np.linspace(0.0, x_hi, DENSE)
        normal = np.array([polynomial.poly_value(poly, 0, xi) for xi in x])
        friction = np.array([polynomial.poly_value(poly, 1, xi) for xi in x])
        if normal.min() <= 0.0:
            continue
        # running extremes at the step's own, or a little inside or outside: refinement is asked for
        margin = 10.0 ** rng.uniform(-15.0, -3.0) * rng.choice([1.0, -1.0])
        ratio = (np.abs(friction) / normal).max()
        cases.append((poly, x_hi, np.array([normal.min() + margin, ratio * (1.0 - margin)])))
    shortcut = []
    for poly, x_hi, extremes in cases:
        got = extremes.copy()
        shortcut.append((contact.scan_step(*_scan_args(poly, x_hi, got)), got))
    counts = {"normal": 0, "ratio": 0}

    def counted(name, proof):
        def wrapper(*args):
            counts[name] += proof(*args)
            return False
        return wrapper

    monkeypatch.setattr(contact, "normal_is_monotone", counted("normal", contact.normal_is_monotone))
    monkeypatch.setattr(contact, "ratio_is_monotone", counted("ratio", contact.ratio_is_monotone))
    for (poly, x_hi, extremes), (x_lost, got) in zip(cases, shortcut):
        want = extremes.copy()
        assert contact.scan_step.py_func(*_scan_args(poly, x_hi, want)) == x_lost
        assert got.tobytes() == want.tobytes()
    # the shortcut was taken, often, where refinement was asked for
    assert counts["normal"] > 100 and counts["ratio"] > 100


def test_a_minimum_inside_the_interval_is_not_called_monotone():
    # N = 1 + (x - 0.5)^2 has its minimum at 0.5: no interval around it is monotone; one beside it is
    poly = np.zeros((2, DEGREE + 1))
    poly[0, :3] = [1.25, -1.0, 1.0]
    curvature = polynomial.curvature_bound(poly, 0, 1.0)
    assert not contact.normal_is_monotone(poly, 0.375, 0.625, curvature)
    assert not contact.normal_is_monotone(poly, 0.25, 0.5, curvature)  # the minimum at its end: slope 0 there
    assert contact.normal_is_monotone(poly, 0.625, 0.75, curvature)
    assert contact.normal_is_monotone(poly, 0.0, 0.125, curvature)


def test_a_friction_through_zero_is_not_called_monotone():
    # F = x - 0.5 changes sign at 0.5: |F|/N has a minimum there, not monotone; beside it, with N = 1, it is
    poly = np.zeros((2, DEGREE + 1))
    poly[0, 0] = 1.0
    poly[1, :2] = [-0.5, 1.0]
    samples = contact.scan_workspace()
    xs = np.arange(9) / 8.0
    samples[0, :9] = 1.0
    samples[1, :9] = xs - 0.5
    curv_n, curv_f = polynomial.curvature_bound(poly, 0, 1.0), polynomial.curvature_bound(poly, 1, 1.0)
    assert not contact.ratio_is_monotone(poly, 0.375, 0.5, curv_n, curv_f, samples, 4, 0.0, 0.0)
    assert contact.ratio_is_monotone(poly, 0.75, 0.875, curv_n, curv_f, samples, 7, 0.0, 0.0)
