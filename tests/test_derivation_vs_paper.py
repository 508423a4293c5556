"""Where the derived BS2 differs from the paper's printed equations (docs/derivation.md), shown term by term."""
import pytest
import sympy as sp

from fmus.controller.bs2 import derivation

# the derivations are cached per process: their tests share one worker
pytestmark = pytest.mark.xdist_group("derivations")


@pytest.fixture(scope="module")
def design():
    return derivation.derive_bs2()


def _d_dx3(expr, d):
    """d/dx3 with f = sqrt(p - s (M/A) x3) depending on x3."""
    return sp.diff(expr, d.x[2]) + sp.diff(expr, d.f) * (-d.s * d.m_over_a / (2 * d.f))


def test_omega4_differs_from_eq_54_in_the_derivative_of_1_over_f(design):
    """(54) adds +lambda yr3/(2 f^3) phi3; the derivative of lambda yr3/f is -s (M/A) times that."""
    d = design
    x1, x2, x3 = d.x[:3]
    lam = d.estimates["lambda_hat"][0]
    yr3 = d.refs[3]
    alpha3 = lam * d.alpha_bar[2] / d.f                     # the paper's alpha3 (66), without the yr3 term
    phi2, phi3 = [x1, x2, 0, 0, 0, 0], [0, 0, x2, x3, 0, 0]
    printed = [-sp.diff(alpha3, x2) * p2 - _d_dx3(alpha3, d) * p3 + lam * yr3 / (2 * d.f ** 3) * p3
               for p2, p3 in zip(phi2, phi3)]
    correction = [(-d.s * d.m_over_a - 1) * lam * yr3 / (2 * d.f ** 3) * p3 for p3 in phi3]
    for mine, theirs, delta in zip(d.omega[3], printed, correction):
        assert sp.simplify(mine - theirs - delta) == 0


def test_pi3_lacks_the_factor_f_of_eq_80(design):
    d = design
    z3, z4 = d.z[2], d.z[3]
    assert sp.simplify(d.pi[0] - d.f * z3 * z4) == 0        # derived; (61) prints z4 z3


def test_pi4_differs_from_eq_62_in_the_derivative_of_1_over_f(design):
    d = design
    lam = d.estimates["lambda_hat"][0]
    x4, z4, yr3 = d.x[3], d.z[3], d.refs[3]
    alpha3 = lam * d.alpha_bar[2] / d.f
    printed = -_d_dx3(alpha3, d) * d.f * x4 * z4 + lam * yr3 / (2 * d.f ** 2) * x4 * z4
    correction = (-d.s * d.m_over_a - 1) * lam * yr3 / (2 * d.f ** 2) * x4 * z4
    assert sp.simplify((d.pi[1] - d.pi[0]) - printed - correction) == 0
