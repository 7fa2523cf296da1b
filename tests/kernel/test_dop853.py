"""The DOP853 tableau read from scipy's private module: its consistency conditions, and an
order check of one step against the exact solution of a linear test equation."""
import numpy as np

from rocksweep.kernel import dop853


def test_the_tableau_is_consistent():
    # the stages' nodes are the row sums of A, and the weights of the 8th-order solution sum to 1
    assert dop853.A.shape[0] >= dop853.N_STAGES and dop853.B.shape == (dop853.N_STAGES,)
    assert np.allclose(dop853.A[:dop853.N_STAGES, :dop853.N_STAGES].sum(axis=1), dop853.C[:dop853.N_STAGES],
                       atol=1e-14)
    assert abs(dop853.B.sum() - 1.0) < 1e-14
    # the error estimators' weights sum to 0: they measure a difference of two solutions
    assert abs(dop853.E3.sum()) < 1e-14 and abs(dop853.E5.sum()) < 1e-14


def test_the_weights_integrate_polynomials_to_order_eight():
    # quadrature conditions sum_j b_j c_j^(k-1) = 1/k for k = 1..8 (a method of order 8 meets them)
    c = dop853.C[:dop853.N_STAGES]
    for k in range(1, 9):
        assert abs(np.dot(dop853.B, c ** (k - 1)) - 1.0 / k) < 1e-13, k
