"""sweep.nastran against matrices and eigenvalues that NASTRAN itself wrote.

Reference data: the NAS2CAM output that ships in pyyeti's test folder
(``pyyeti/tests/nas2cam_extseout/``).  Each ``nas2cam*.op4`` holds, per
superelement, KAA and MAA, and for the residual (written last) NASTRAN's
eigenvalues LAMBDA and a-set modes PHA; the companion ``.op2`` holds the USET
table (DOF labels), and ``assemble.out`` is the f06 of the run that produced
``nas2cam.op4`` (its REAL EIGENVALUES table).

- ``nas2cam.op4``: residual KAA/MAA 54x54 (double), LAMBDA 54x1 (stored in
  single precision), PHA 54x54; free-free, 6 rigid-body modes.  NX Nastran 9.
- ``nas2cam_notall6_nx2021.op4``: residual KAA/MAA 29x29 (double), LAMBDA
  10x1; three 6-DOF grids, one grid with a single a-set component, 10 SPOINTs.
- ``nas2cam_notall6_msc2017.op4``: the same model from MSC Nastran 2017,
  everything stored in single precision.

Tolerances.  Elastic eigenvalues: relative 2e-7 against LAMBDA, which is about
three float32 roundings (2**-24 = 6e-8; the 54-DOF LAMBDA is stored in single
precision) -- our double-precision eigh of a 54-DOF model is accurate to
~1e-9 relative here, so the bound is set by NASTRAN's storage; the worst seen
is 5.1e-8.  Against the f06 table: relative 1e-6, twice the rounding of its
7 printed digits (worst seen 3.6e-7).  Rigid-body eigenvalues are round-off
on both sides (~1e-8); they are compared absolutely, |w2| <= 1e-6 times the
first elastic eigenvalue.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.sparse as sp

pyyeti = pytest.importorskip("pyyeti", reason="pyyeti (the `nastran` extra) reads NASTRAN OP4/OP2 files")
from pyyeti.nastran import bulk, op4  # noqa: E402

from sweep import nastran  # noqa: E402
from sweep.errors import InputError  # noqa: E402
from sweep.modal import sparse_lowest_modes  # noqa: E402

REF = Path(pyyeti.__file__).parent / "tests" / "nas2cam_extseout"

#: (op4 basename, f06 with the same run's eigenvalue table or None, DOF count, LAMBDA length)
MODELS = {
    "nx9_54dof": ("nas2cam", "assemble.out", 54, 54),
    "nx2021_29dof": ("nas2cam_notall6_nx2021", None, 29, 10),
    "msc2017_29dof_single": ("nas2cam_notall6_msc2017", None, 29, 10),
}
N_RIGID = 6
RTOL_OP4 = 2e-7
RTOL_F06 = 1e-6
RIGID_FRACTION = 1e-6


def ref_file(name: str) -> Path:
    path = REF / name
    if not path.is_file():
        pytest.skip(f"pyyeti's reference file {path} is not installed")
    return path


def residual(basename: str, sparse=None):
    """KAA, MAA of the residual (the last occurrence) and NASTRAN's LAMBDA, PHA."""
    path = ref_file(basename + ".op4")
    km = nastran.read_op4(path, ["KAA#-1", "MAA#-1"], sparse=sparse)
    # LAMBDA is stored once per superelement that has modes: 1x in nas2cam.op4, 2x in the others
    lam_name = "lambda" if "lambda" in nastran.list_op4(path) else "lambda#-1"
    other = nastran.read_op4(path, [lam_name, "pha"], square=False)
    return km["KAA#-1"], km["MAA#-1"], other[lam_name].ravel(), other["pha"]


def split_rigid(lam: np.ndarray):
    rigid, elastic = lam[:N_RIGID], lam[N_RIGID:]
    return rigid, elastic


def assert_match_nastran(w2, lam, rtol, what):
    n = len(lam)
    rigid_ours, elastic_ours = split_rigid(w2[:n])
    rigid_nas, elastic_nas = split_rigid(lam)
    scale = RIGID_FRACTION * elastic_nas[0]
    assert np.all(np.abs(rigid_nas) <= scale), f"{what}: NASTRAN's rigid-body eigenvalues {rigid_nas}"
    assert np.all(np.abs(rigid_ours) <= scale), f"{what}: our rigid-body eigenvalues {rigid_ours}"
    rel = np.abs(elastic_ours - elastic_nas) / elastic_nas
    assert rel.max() <= rtol, f"{what}: worst relative eigenvalue error {rel.max():.3g} (mode {N_RIGID + rel.argmax() + 1})"


def separated(lam: np.ndarray, gap: float = 1e-4) -> np.ndarray:
    """Elastic modes whose eigenvalue is at least `gap` (relative) from its neighbours."""
    lam = np.asarray(lam)
    ok = np.zeros(len(lam), bool)
    for i in range(N_RIGID, len(lam)):
        near = [abs(lam[j] - lam[i]) for j in (i - 1, i + 1) if N_RIGID <= j < len(lam)]
        ok[i] = all(d > gap * lam[i] for d in near)
    return ok


def mac(a: np.ndarray, b: np.ndarray, M) -> np.ndarray:
    """Mass-weighted modal assurance criterion column by column."""
    num = np.einsum("ij,ij->j", a, M @ b) ** 2
    return num / (np.einsum("ij,ij->j", a, M @ a) * np.einsum("ij,ij->j", b, M @ b))


# --------------------------------------------------------------------------- NASTRAN's eigenvalues


@pytest.mark.parametrize("model", list(MODELS))
def test_dense_eigenvalues_match_nastran_lambda(model):
    basename, _f06, n, nlam = MODELS[model]
    K, M, lam, pha = residual(basename)
    assert isinstance(K, np.ndarray) and isinstance(M, np.ndarray)
    assert K.dtype == M.dtype == np.float64
    assert K.shape == M.shape == (n, n) and lam.shape == (nlam,) and pha.shape == (n, nlam)
    w2, phi = sl.eigh(K, M)
    assert_match_nastran(w2, lam, RTOL_OP4, model)
    # and the mode shapes are NASTRAN's (PHA), for every well-separated elastic mode
    ok = separated(lam)
    assert ok.sum() >= nlam - N_RIGID - 2
    assert mac(phi[:, :nlam][:, ok], pha[:, ok], M).min() > 1 - 1e-8


def test_dense_eigenvalues_match_nastran_f06_table():
    basename, f06, n, nlam = MODELS["nx9_54dof"]
    K, M, lam, _pha = residual(basename)
    table = bulk.rdeigen(str(ref_file(f06)))
    printed = table[0]["eigenvalue"].to_numpy()  # residual superelement 0
    assert printed.shape == (nlam,)
    # the f06 and the OP4 are the same NASTRAN run
    assert_match_nastran(lam, printed, RTOL_F06, "LAMBDA vs f06")
    assert_match_nastran(sl.eigh(K, M, eigvals_only=True), printed, RTOL_F06, "eigh vs f06")


@pytest.mark.parametrize("model", ["nx9_54dof", "nx2021_29dof"])
def test_sparse_lowest_modes_match_nastran(model):
    basename, _f06, n, nlam = MODELS[model]
    K, M, lam, pha = residual(basename, sparse=True)
    assert sp.isspmatrix_csr(K) and sp.isspmatrix_csr(M)
    nmodes = min(20, nlam)
    w2, psi = sparse_lowest_modes(K, M, nmodes, f"NASTRAN {basename} residual")
    assert np.all(np.diff(w2) >= 0)
    assert_match_nastran(w2, lam[:nmodes], RTOL_OP4, model)
    np.testing.assert_allclose(psi.T @ (M @ psi), np.eye(nmodes), atol=1e-9)
    ok = separated(lam[:nmodes])
    assert mac(psi[:, ok], pha[:, :nmodes][:, ok], M).min() > 1 - 1e-8


def test_dense_and_sparse_reads_agree_exactly():
    path = ref_file("nas2cam.op4")
    dense = nastran.read_op4(path, ["kaa#3", "maa#3"], sparse=False)
    csr = nastran.read_op4(path, ["kaa#3", "maa#3"], sparse=True)
    for key in dense:
        assert isinstance(dense[key], np.ndarray) and sp.isspmatrix_csr(csr[key])
        assert np.array_equal(dense[key], csr[key].toarray())


def test_single_precision_file_is_widened_to_float64():
    path = ref_file("nas2cam_notall6_msc2017.op4")
    raw = op4.OP4().listload(str(path), ["kaa"])[1][-1]
    K = nastran.read_op4(path, "kaa#-1")["kaa#-1"]
    assert K.dtype == np.float64
    assert np.array_equal(K, np.asarray(raw, dtype=np.float64))


# --------------------------------------------------------------------------- DOF labels


def assert_labels_order_kaa_rows(base: str, dofs: np.ndarray):
    """NASTRAN's own data fix the order: the a-set rows of PHG (g-set modes) are PHA."""
    g_dofs = nastran.read_dofs(ref_file(base + ".op2"), dofset="g")
    mats = nastran.read_op4(ref_file(base + ".op4"), ["phg", "pha", "kaa#-1"], square=False)
    assert mats["phg"].shape[0] == len(g_dofs) and mats["kaa#-1"].shape[0] == len(dofs)
    row = {tuple(d): i for i, d in enumerate(g_dofs.tolist())}
    assert len(row) == len(g_dofs)
    rows = [row[tuple(d)] for d in dofs.tolist()]
    assert np.array_equal(mats["phg"][rows], mats["pha"])


def test_read_dofs_labels_rows_of_kaa_in_nastran_order():
    base = "nas2cam_notall6_nx2021"
    dofs = nastran.read_dofs(ref_file(base + ".op2"))  # residual a-set
    assert dofs.dtype == np.int64 and dofs.shape == (29, 2)
    grids = {g: sorted(dofs[dofs[:, 0] == g, 1].tolist()) for g in np.unique(dofs[:, 0])}
    assert grids[373] == grids[411] == grids[441] == [1, 2, 3, 4, 5, 6]
    assert grids[475] == [2]  # the grid with a single a-set component
    assert [g for g, c in grids.items() if c == [0]] == list(range(7590001, 7590011))  # 10 SPOINTs
    assert_labels_order_kaa_rows(base, dofs)


def test_read_dofs_of_the_54_dof_model_and_bad_requests():
    op2_path = ref_file("nas2cam.op2")
    dofs = nastran.read_dofs(op2_path)
    # NASTRAN's internal sort, not ascending ids: 22 modal SPOINTs of SE 101,
    # the 4 boundary grids, then 8 modal SPOINTs of SE 102
    expected = (
        [[i, 0] for i in range(1995001, 1995023)]
        + [[g, c] for g in (3, 11, 19, 27) for c in range(1, 7)]
        + [[i, 0] for i in range(2995001, 2995009)]
    )
    assert dofs.tolist() == expected
    assert_labels_order_kaa_rows("nas2cam", dofs)
    assert nastran.read_dofs(op2_path, superelement=102).shape[1] == 2
    with pytest.raises(InputError, match=r"superelement 7.*present: 0, 101, 102"):
        nastran.read_dofs(op2_path, superelement=7)
    with pytest.raises(InputError, match=r"dofset.*'zz'"):
        nastran.read_dofs(op2_path, dofset="zz")
    with pytest.raises(InputError, match="not a readable NAS2CAM"):
        nastran.read_dofs(ref_file("nas2cam.op4"))  # an op4 is not an op2
    with pytest.raises(InputError, match="no such"):
        nastran.read_dofs(op2_path.with_name("missing.op2"))


# --------------------------------------------------------------------------- round trip


def small_pair():
    rng = np.random.default_rng(7)
    n = 7
    A = rng.standard_normal((n, n)) * 1e3
    K = A @ A.T  # full symmetric, values with all 53 bits in use
    K[0, 3] = K[3, 0] = 0.0
    M = np.diag(rng.uniform(0.5, 2.0, n)) * np.pi
    M[1, 2] = M[2, 1] = 1e-7 / 3
    return K, M


@pytest.mark.parametrize("binary", [True, False], ids=["binary", "ascii"])
@pytest.mark.parametrize("layout", ["dense", "bigmat", "nonbigmat"])
def test_round_trip_is_exact(tmp_path, binary, layout):
    K, M = small_pair()
    path = tmp_path / f"km_{layout}_{'bin' if binary else 'asc'}.op4"
    op4.write(str(path), ["KAA", "MAA"], [K, M], binary=binary, sparse=layout)
    assert nastran.list_op4(path) == {"kaa": K.shape, "maa": M.shape}
    got = nastran.read_op4(path, ["KAA", "maa"])
    assert list(got) == ["KAA", "maa"]
    for value, ref in ((got["KAA"], K), (got["maa"], M)):
        assert isinstance(value, np.ndarray) and value.dtype == np.float64
        assert np.array_equal(value, ref)
    csr = nastran.read_op4(path, ["kaa"], sparse=True)["kaa"]
    assert sp.isspmatrix_csr(csr) and np.array_equal(csr.toarray(), K)


def test_round_trip_big_endian_binary(tmp_path):
    K, M = small_pair()
    path = tmp_path / "be.op4"
    op4.write(str(path), ["k", "m"], [K, M], endian=">")
    got = nastran.read_op4(path, ["k", "m"])
    assert np.array_equal(got["k"], K) and np.array_equal(got["m"], M)


def test_large_sparse_matrix_stays_sparse(tmp_path):
    n = nastran.SPARSE_MIN_ORDER + 200
    K = sp.diags([-np.ones(n - 1), 2.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr") * 1.5e6
    M = sp.identity(n, format="csr") * 0.25
    path = tmp_path / "big.op4"
    op4.write(str(path), ["kaa", "maa"], [K, M], sparse="bigmat")
    got = nastran.read_op4(path, ["kaa", "maa"])
    assert sp.isspmatrix_csr(got["kaa"]) and sp.isspmatrix_csr(got["maa"])
    assert (got["kaa"] != K).nnz == 0 and (got["maa"] != M).nnz == 0
    dense = nastran.read_op4(path, ["maa"], sparse=False)["maa"]
    assert isinstance(dense, np.ndarray) and np.array_equal(dense, M.toarray())


# --------------------------------------------------------------------------- bad input


@pytest.fixture()
def km_file(tmp_path):
    K, M = small_pair()
    path = tmp_path / "model.op4"
    op4.write(str(path), ["KAA", "MAA", "PHI", "K3"], [K, M, K[:, :3], np.eye(3)])
    return path


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.op4"
    with pytest.raises(InputError, match="no such OP4 file") as err:
        nastran.read_op4(path, ["kaa"])
    assert str(path) in str(err.value)
    with pytest.raises(InputError, match="no such OP4 file"):
        nastran.list_op4(path)
    with pytest.raises(InputError, match="directory"):
        nastran.read_op4(tmp_path, ["kaa"])  # pyyeti would open a file dialog


def test_missing_matrix_lists_the_names_present(km_file):
    with pytest.raises(InputError) as err:
        nastran.read_op4(km_file, ["KAA", "KHH"])
    msg = str(err.value)
    assert str(km_file) in msg and "khh" in msg.lower()
    assert "kaa 7x7" in msg and "maa 7x7" in msg and "phi 7x3" in msg and "k3 3x3" in msg
    assert "\n" not in msg


def test_non_square_and_mismatched(km_file):
    with pytest.raises(InputError, match=r"PHI: matrix is 7x3, not square") as err:
        nastran.read_op4(km_file, ["KAA", "PHI"])
    assert str(km_file) in str(err.value)
    with pytest.raises(InputError, match=r"K3: matrix is 3x3 but 'KAA' is 7x7"):
        nastran.read_op4(km_file, ["KAA", "K3"])
    assert nastran.read_op4(km_file, ["phi"], square=False)["phi"].shape == (7, 3)


def test_duplicated_names_need_an_occurrence():
    path = ref_file("nas2cam.op4")
    listing = nastran.list_op4(path)
    assert listing["kaa#1"] == (46, 46) and listing["kaa#3"] == (54, 54) and listing["lambda"] == (54, 1)
    with pytest.raises(InputError, match=r"'kaa' is stored 3 times \(46x46, 32x32, 54x54\)"):
        nastran.read_op4(path, ["kaa", "maa"])
    with pytest.raises(InputError, match=r"kaa#4: occurrence 4"):
        nastran.read_op4(path, ["kaa#4"])
    with pytest.raises(InputError, match=r"kaa#x: occurrence after '#' must be an integer"):
        nastran.read_op4(path, ["kaa#x"])
    a = nastran.read_op4(path, ["kaa#3"])["kaa#3"]
    b = nastran.read_op4(path, ["kaa#-1"])["kaa#-1"]
    assert np.array_equal(a, b)


def test_damaged_and_foreign_files(tmp_path, km_file):
    data = km_file.read_bytes()
    cut = tmp_path / "cut.op4"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(InputError, match="not a readable NASTRAN OP4 file|damaged"):
        nastran.read_op4(cut, ["maa"])
    text = tmp_path / "notes.op4"
    text.write_text("this is not an OP4 file\n")
    with pytest.raises(InputError, match="not a readable NASTRAN OP4 file"):
        nastran.list_op4(text)
    empty = tmp_path / "empty.op4"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="not a readable NASTRAN OP4 file"):
        nastran.read_op4(empty, ["kaa"])


def test_complex_matrix_is_refused(tmp_path):
    path = tmp_path / "c.op4"
    op4.write(str(path), ["kaa"], [np.eye(3) * (1 + 1j)])
    with pytest.raises(InputError, match=r"kaa: matrix is complex double"):
        nastran.read_op4(path, ["kaa"])


def test_bad_arguments(km_file):
    with pytest.raises(InputError, match="no matrix names"):
        nastran.read_op4(km_file, [])
    with pytest.raises(InputError, match="non-empty string"):
        nastran.read_op4(km_file, ["kaa", 3])
    with pytest.raises(InputError, match="sparse must be"):
        nastran.read_op4(km_file, ["kaa"], sparse="yes")


def test_missing_pyyeti_says_which_extra(monkeypatch, km_file):
    for mod in ("pyyeti", "pyyeti.nastran", "pyyeti.nastran.op4", "pyyeti.nastran.op2", "pyyeti.nastran.n2p"):
        monkeypatch.setitem(sys.modules, mod, None)
    with pytest.raises(InputError, match=r"pip install -e '\.\[nastran\]'"):
        nastran.read_op4(km_file, ["kaa"])
    with pytest.raises(InputError, match=r"nastran extra"):
        nastran.list_op4(km_file)
    with pytest.raises(InputError, match=r"nastran extra"):
        nastran.read_dofs(km_file)
