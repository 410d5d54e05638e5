"""Bad structural input gives one clear error type (a SweepError) that names
the object and the offending value, never a traceback from inside SciPy."""

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from sweep.entities import Station
from sweep.errors import ModelError, SweepError
from sweep.examples.stores import builtin_store_models
from sweep.fem import BeamSection, StructureBuilder
from sweep.modal import aircraft_modes, reduce_store, rigid_store_model


def small_aircraft():
    """A free-free beam 'aircraft' with one station at its tip."""
    b = StructureBuilder("toy")
    for i in range(11):
        b.add_grid(i + 1, [i * 0.5, 0.0, 0.0])
    b.add_beam_chain(range(1, 12), [0, 0, 1], lambda s: BeamSection(1e8, 1e6, 1e6, 1e6, 20.0, 1.0))
    model = b.assemble()
    st = Station(name="tip", kind="point", interface=tuple((11, c) for c in range(1, 7)))
    return model, st


def test_error_hierarchy():
    assert issubclass(ModelError, SweepError)


def test_non_symmetric_mass_is_named():
    model, st = small_aircraft()
    M = model.M.tolil()
    M[3, 9] += 1.0
    bad = dataclasses.replace(model, M=M.tocsr())
    with pytest.raises(ModelError, match=r"mass matrix: not symmetric.*grid 1, component 4.*grid 2, component 4"):
        aircraft_modes(bad, [st], {"tip": np.eye(6)}, 8)


def test_indefinite_mass_names_eigenvalue_and_dof():
    model, st = small_aircraft()
    M = model.M.tolil()
    M[20, 20] = -5.0  # grid 4, component 3
    bad = dataclasses.replace(model, M=M.tocsr())
    with pytest.raises(ModelError, match=r"not positive semi-definite: diagonal term at DOF \(grid 4, component 3\) is -5"):
        aircraft_modes(bad, [st], {"tip": np.eye(6)}, 8)


def test_indefinite_mass_with_positive_diagonal_is_found():
    model, st = small_aircraft()
    M = model.M.tolil()
    M[20, 26] = M[26, 20] = 50.0  # off-diagonal coupling larger than the diagonals
    bad = dataclasses.replace(model, M=M.tocsr())
    with pytest.raises(ModelError, match=r"not positive semi-definite: eigenvalue -"):
        aircraft_modes(bad, [st], {"tip": np.eye(6)}, 8)


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_non_finite_stiffness(value):
    model, st = small_aircraft()
    K = model.K.tolil()
    K[7, 7] = value
    bad = dataclasses.replace(model, K=K.tocsr())
    with pytest.raises(ModelError, match=r"stiffness matrix: non-finite value (nan|inf) at DOF \(grid 2, component 2\)"):
        aircraft_modes(bad, [st], {"tip": np.eye(6)}, 8)


def test_station_interface_naming_missing_dof():
    model, st = small_aircraft()
    st = dataclasses.replace(st, interface=((11, 1), (11, 2), (11, 3), (11, 4), (11, 5), (99, 6)))
    with pytest.raises(ModelError, match=r"grid 99, component 6\) does not exist"):
        aircraft_modes(model, [st], {"tip": np.eye(6)}, 8)


def test_station_interface_must_have_six_dofs():
    model, st = small_aircraft()
    st = dataclasses.replace(st, interface=((11, 1), (11, 2)))
    with pytest.raises(ModelError, match=r"station 'tip': interface has 2 DOFs, expected 6"):
        aircraft_modes(model, [st], {"tip": np.eye(6)}, 8)


def test_store_with_redundant_connection_is_named():
    """A store grounded internally (a spring to the ground inside the store
    model) strains its constraint modes: not statically determinate."""
    tank = builtin_store_models()["mk82"]
    K = tank.K.copy()
    K[10, 10] += 1e7  # a grounded spring on an internal DOF
    bad = dataclasses.replace(tank, K=K)
    with pytest.raises(ModelError, match=r"store 'mk82': the connection is not statically determinate"):
        reduce_store(bad)


def test_store_with_a_mechanism_is_named():
    """Interface coordinates that leave a rigid motion free."""
    pod = builtin_store_models()["tgp"]
    # a pod with no stiffness at all: clamping its interface holds nothing else
    bad = dataclasses.replace(pod, K=np.zeros_like(pod.K))
    with pytest.raises(ModelError, match=r"store 'tgp': clamped at its six interface DOFs it still moves freely"):
        reduce_store(bad)


def test_store_with_nan_mass():
    pod = builtin_store_models()["tgp"]
    M = pod.M.copy()
    M[7, 7] = np.nan
    with pytest.raises(ModelError, match=r"store 'tgp' mass matrix: non-finite value nan"):
        reduce_store(dataclasses.replace(pod, M=M))


def test_rigid_store_inputs_are_checked():
    pts = np.zeros((6, 3))
    with pytest.raises(ModelError, match=r"store 'x': mass must be positive, got -1"):
        rigid_store_model("x", mass=-1.0, cg=[0, 0, 0], inertia=np.eye(3), interface_points=pts, interface_components=range(1, 7), kind="k")
    with pytest.raises(ModelError, match=r"inertia tensor about the CG is not positive semi-definite"):
        rigid_store_model("x", mass=1.0, cg=[0, 0, 0], inertia=-np.eye(3), interface_points=pts, interface_components=range(1, 7), kind="k")
    with pytest.raises(ModelError, match=r"do not fix the six rigid-body motions"):
        rigid_store_model("x", mass=1.0, cg=[0, 0, 0], inertia=np.eye(3), interface_points=pts, interface_components=[1, 1, 3, 4, 5, 6], kind="k")


def test_two_point_rigid_store_matches_rigid_body_theory():
    """Eq. 15 for a rigid store on the paper's two-point interface: m_R equals
    T^-T M_O T^-1 with M_O the textbook rigid-body mass matrix, and the
    interface coordinates recover the physical mass, CG and inertia."""
    d = 0.762
    pts = np.array([[-d / 2, 0, 0]] * 2 + [[d / 2, 0, 0]] * 4)
    comps = [2, 3, 1, 2, 3, 4]
    m, cg = 300.0, np.array([0.2, 0.0, -0.5])
    J = np.diag([8.0, 150.0, 140.0])
    s = reduce_store(rigid_store_model("pod", mass=m, cg=cg, inertia=J, interface_points=pts, interface_components=comps, kind="pylon"))
    # unit vertical motion of both lugs = pure plunge: generalized mass m
    plunge = np.array([0, 1, 0, 0, 1, 0], dtype=float)
    assert np.isclose(plunge @ s.m_R @ plunge, m)
    # unit fore-aft motion of the aft lug (only lug with X) = fore-aft translation
    fore_aft = np.array([0, 0, 1, 0, 0, 0], dtype=float)
    # a fore-aft translation of the store also needs no rotation: its mass is m
    assert np.isclose(fore_aft @ s.m_R @ fore_aft, m)
    # pitch about the lug midpoint: Z_fwd = +theta d/2, Z_aft = -theta d/2 (theta about y)
    th = 1e-3
    pitch = np.array([0, th * d / 2, 0, 0, -th * d / 2, 0])
    # rigid rotation theta about y through the origin: kinetic energy 2T = theta^2 (J_yy + m (x^2 + z^2))
    expected = th**2 * (J[1, 1] + m * (cg[0] ** 2 + cg[2] ** 2))
    # the pitch also moves the aft lug fore-aft by theta*z = 0 (lugs at z = 0): exact
    assert np.isclose(pitch @ s.m_R @ pitch, expected, rtol=1e-12)
