"""Cross-sections (scenarios.sections): stiffness and rotary inertia from the shape, checked against the
closed forms and, through the model's mass and Hessian, against the small-amplitude vibrations of a
clamped–free rod (Euler–Bernoulli bending, Saint-Venant torsion)."""

import math

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.sparse as sp

from dersim.initial import build_initial_state
from dersim.model import build_model
from dersim.system import RodSystem
from scenarios.build import scene_from_dict
from scenarios.errors import SceneError

BETA_1 = 1.8751040687119611  # first root of 1 + cos β cosh β = 0 (clamped–free beam)


def section(**keys):
    return scene_from_dict({"section": keys}).section


def test_the_default_rectangle_is_unchanged() -> None:
    s = section()
    b = (1.0 + 0.33) / (6.0 * 0.3228)
    assert (s.shape, s.a, s.b) == ("rectangle", b * 20.0 ** 2, b)
    assert s.rotational_inertia == (0.05 ** 2 + (0.05 / 20.0) ** 2) / 12.0


def test_circle_and_ellipse_closed_forms() -> None:
    circle = section(shape="circle", radius=0.01, poisson=0.3)
    assert circle.a == circle.b == pytest.approx(1.3, rel=1e-15)
    assert circle.width == circle.thickness == 0.02
    assert circle.rotational_inertia == pytest.approx(0.01 ** 2 / 2.0, rel=1e-15)
    round_ellipse = section(shape="ellipse", width=0.02, width_to_thickness=1.0, poisson=0.3)
    assert (round_ellipse.a, round_ellipse.b) == pytest.approx((circle.a, circle.b), rel=1e-15)
    assert round_ellipse.rotational_inertia == pytest.approx(circle.rotational_inertia, rel=1e-15)
    flat = section(shape="ellipse", width=0.03, thickness=0.01, poisson=0.3)
    assert flat.a / flat.b == pytest.approx(9.0, rel=1e-14)  # EI1/EI2 = (w/t)²
    assert flat.b == pytest.approx(1.3 * (0.03 ** 2 + 0.01 ** 2) / (2 * 0.03 ** 2), rel=1e-14)


def test_thickness_is_another_way_to_give_the_aspect_ratio() -> None:
    a = section(width=0.04, thickness=0.002)
    b = section(width=0.04, width_to_thickness=20.0)
    assert (a.a, a.b, a.thickness) == pytest.approx((b.a, b.b, b.thickness), rel=1e-15)


def test_explicit_overrides_win() -> None:
    s = section(shape="circle", radius=0.01, a=3.0, b=2.0, rotational_inertia=1e-3)
    assert (s.a, s.b, s.rotational_inertia) == (3.0, 2.0, 1e-3)


@pytest.mark.parametrize("keys, key, fragment", [
    ({"shape": "circle"}, "section.radius", "is required with section.shape = 'circle'"),
    ({"shape": "circle", "radius": 0.01, "width": 0.02}, "section.width", "is not used by"),
    ({"shape": "ellipse", "torsion_lambda": 0.3}, "section.torsion_lambda", "is not used by"),
    ({"radius": 0.01}, "section.radius", "is not used by section.shape = 'rectangle'"),
    ({"thickness": 0.001, "width_to_thickness": 10.0}, "section.thickness", "conflicts with"),
    ({"width": 0.01, "thickness": 0.02}, "section.thickness", "[1, 1e4]"),
    ({"shape": "square"}, "section.shape", "one of ['rectangle', 'ellipse', 'circle']"),
    ({"rotational_inertia": 0.0}, "section.rotational_inertia", "(0, inf)"),
])
def test_section_keys_are_checked(keys: dict, key: str, fragment: str) -> None:
    with pytest.raises(SceneError) as err:
        section(**keys)
    assert err.value.key == key and fragment in str(err.value) and "\n" not in str(err.value)


def clamped_free_modes(keys: dict, vertices: int = 101):
    """Angular frequencies of the straight clamped–free rod of length 1 (generalized eigenproblem of
    the Hessian and the lumped mass on the free DoFs) and each mode's kinetic-energy share in twist."""
    scene = scene_from_dict({"rod": {"closed": False, "length": 1.0, "vertices": vertices},
                             "section": {"stretch_stiffness": 1e5, **keys},
                             "boundary": {"clamp": [{"end": "start"}]}, "output": {"logs": []}})
    model = build_model(scene)
    init = build_initial_state(model, scene)
    system = RodSystem(model, init.q, init.d1)
    ev = system.evaluate(init.q, True)
    n = model.n_dof
    hess = sp.csr_matrix((ev.hessian_data.copy(), system.indices, system.indptr), shape=(n, n)).toarray()
    free = np.setdiff1d(np.arange(n), model.fixed_dofs)
    mass = model.mass_diagonal[free]
    w2, modes = sl.eigh(hess[np.ix_(free, free)], np.diag(mass))
    twist = np.isin(free, np.arange(3, n, 4))
    share = (modes[twist] ** 2 * mass[twist, None]).sum(0) / (modes ** 2 * mass[:, None]).sum(0)
    return np.sqrt(w2), share, scene


@pytest.mark.parametrize("keys", [
    {"shape": "circle", "radius": 0.02, "poisson": 0.3},
    {"shape": "ellipse", "width": 0.04, "thickness": 0.01, "poisson": 0.4},
    {"shape": "circle", "radius": 0.02, "rotational_inertia": 1e-3},
])
def test_vibration_frequencies_follow_from_the_section(keys: dict) -> None:
    """Torsion ω = (π/2L) √(GJ/ρI_p) and bending ω = β₁² √(EI/ρA)/L² in both planes, to 0.1 %.
    The clamp holds the first edge, so the free length is L = 1 − h/2 (h the edge length)."""
    omega, share, scene = clamped_free_modes(keys)
    sec = scene.section
    free_length = 1.0 - 0.5 / 100
    torsion = omega[share > 0.9][0]
    assert torsion == pytest.approx(math.pi / (2 * free_length) / math.sqrt(sec.rotational_inertia),
                                    rel=1e-3)
    bending = np.sort(omega[share < 0.1])[:2]
    expected = np.sort([BETA_1 ** 2 * math.sqrt(k) / free_length ** 2 for k in (sec.a, sec.b)])
    np.testing.assert_allclose(bending, expected, rtol=1e-3)
