"""SID_FEM: the index conventions for Gr, Ge and Oe on a two-mass body whose invariants are known
in closed form (read off the text itself, so a transposed block fails), and an exact write/read
round trip of a reduced body."""

import re

import numpy as np
import pytest
import scipy.sparse as sp

from formats.body_file import read_body, write_body
from formats.sid import export_sid, read_sid, sid_body, sid_text
from reduction.invariants import mass_invariants
from wheelflex.errors import FormatError

M, L = 3.0, 0.7  # two point masses M at x = +-L e_x
A = L * np.sqrt(2 * M)


def two_mass_invariants():
    """Vectors: 1 stretches the pair along x, 2 moves the masses +-z (unit modal mass each)."""
    coordinates = np.array([[L, 0.0, 0.0], [-L, 0.0, 0.0]])
    s = 1 / np.sqrt(2 * M)
    vectors = np.zeros((6, 2))
    vectors[[0, 3], 0] = s, -s
    vectors[[2, 5], 1] = s, -s
    inv = mass_invariants(sp.diags([M, M]).tocsr(), coordinates, sp.identity(6, format="csr"), vectors)
    return {k: getattr(inv, k) for k in ("ct", "cr", "s", "inertia_first_order", "gr", "ge", "oe", "shape_shape")}


def entries(text: str, block: str) -> dict[tuple[int, ...], float]:
    body = re.search(rf"^{block}\n(.*?)^end {block}$", text, re.S | re.M).group(1)
    out = {}
    for m in re.finditer(r"m([01])\(\s*([\d,\s]+)\)\s*=\s*(\S+)", body):
        out[(int(m.group(1)),) + tuple(int(v) for v in m.group(2).split(","))] = float(m.group(3).replace("D", "E"))
    return out


@pytest.fixture(scope="module")
def two_mass_text():
    inv = two_mass_invariants()
    sid = sid_body(2 * M, np.zeros(3), np.diag([0.0, 2 * M * L**2, 2 * M * L**2]) + 1e-3 * np.eye(3), inv,
                   np.eye(2), np.diag([1e4, 4e4]), np.zeros((2, 2)))
    return sid, sid_text(sid)


def test_closed_form_invariants_of_the_two_mass_body():
    inv = two_mass_invariants()
    assert np.allclose(inv["ct"], 0) and np.allclose(inv["cr"][:, 0], 0)
    assert np.allclose(inv["cr"][:, 1], [0, -A, 0])  # x x phi_2 = L e_x x e_z / s = -A e_y
    assert np.allclose(inv["ge"][0, 1], [0, -2, 0]) and np.allclose(inv["ge"][1, 0], [0, 2, 0])
    assert np.allclose(inv["oe"][0], [0, -A, -A, 0, 0, 0])  # spin about z stretches: force -Oe.w = +A wz^2
    assert np.allclose(inv["oe"][1], [0, 0, 0, 0, 0, A])  # the wx*wz column
    assert np.allclose(inv["inertia_first_order"][0], np.diag([0, 2 * A, 2 * A]))  # d(sum m x^2)/dq
    assert np.allclose(inv["gr"][0], np.diag([0, 2 * A, 2 * A]))
    assert np.allclose(inv["gr"][1], np.array([[0, 0, 0], [0, 0, 0], [-2 * A, 0, 0]]))
    assert np.allclose(inv["shape_shape"][0, 1], np.outer([1, 0, 0], [0, 0, 1]))


def test_gr_ge_oe_land_where_the_format_document_says(two_mass_text):
    _, text = two_mass_text
    ge = entries(text, "Ge")  # m0(i, 3(j-1)+k): three columns per mode, k the omega component
    assert ge == {(0, 1, 5): pytest.approx(-2.0), (0, 2, 2): pytest.approx(2.0)}
    gr = entries(text, "Gr")  # m0(p, 3(j-1)+r)
    assert gr[(0, 2, 2)] == pytest.approx(2 * A) and gr[(0, 3, 3)] == pytest.approx(2 * A)
    assert gr[(0, 3, 4)] == pytest.approx(-2 * A) and len(gr) == 3
    oe = entries(text, "Oe")  # columns wx^2 wy^2 wz^2 wx*wy wy*wz wx*wz
    assert oe == {(0, 1, 2): pytest.approx(-A), (0, 1, 3): pytest.approx(-A), (0, 2, 6): pytest.approx(A)}
    cr = entries(text, "Cr")  # m0(j, p)
    assert cr == {(0, 2, 2): pytest.approx(-A)}
    j = entries(text, "J")  # m1(p, r, j)
    assert j[(1, 2, 2, 1)] == pytest.approx(2 * A) and j[(1, 3, 3, 1)] == pytest.approx(2 * A)
    assert "structure    = 2" in text.split("\nJ\n")[1].split("end J")[0]


def test_two_mass_round_trip_is_exact(two_mass_text, tmp_path):
    sid, text = two_mass_text
    path = tmp_path / "two_mass.SID_FEM"
    path.write_text(text)
    back = read_sid(path)
    for key in ("first_moment", "ct", "inertia", "inertia_first_order", "cr", "me", "gr", "ge", "oe", "ke", "de"):
        assert np.array_equal(getattr(back, key), getattr(sid, key)), key
    assert back.mass == sid.mass and back.mode_names == sid.mode_names


def test_reduced_body_round_trip(tmp_path):
    from test_body_file import cylinder_body

    body, mesh = cylinder_body()
    write_body(body, tmp_path / "body.h5", mesh.nodes)
    stored = read_body(tmp_path / "body.h5")
    sid = export_sid(stored, tmp_path / "body.SID_FEM")
    back = read_sid(tmp_path / "body.SID_FEM")
    for key in ("ct", "cr", "gr", "ge", "oe", "inertia_first_order"):
        assert np.array_equal(getattr(back, key), np.asarray(stored.invariants[key])), key
    assert np.array_equal(back.ke, stored.modal_stiffness) and np.array_equal(back.de, stored.modal_damping)
    assert [n.name for n in back.nodes] == [itf.name for itf in stored.interfaces]
    top = back.nodes[0]
    assert np.array_equal(top.phi, np.asarray(stored.interfaces[0].shapes)[:3, stored.n_rigid:])
    assert np.array_equal(top.psi, np.asarray(stored.interfaces[0].shapes)[3:6, stored.n_rigid:])
    assert np.allclose(back.first_moment, stored.mass * stored.centre_of_mass, rtol=0, atol=0)
    assert len(sid.nodes) == len(back.nodes)


@pytest.mark.parametrize("damage, where", [
    (lambda t: t.replace("nelastq        = 2", "nelastq        = 3"), "line"),
    (lambda t: t.replace("m0( 1, 5) = ", "m0( 1, 99) = "), "line"),
    (lambda t: t.replace("end Ge", "end Gx"), "line"),
    (lambda t: t[: len(t) // 2], "line"),
    (lambda t: t.replace("D+00", "Q+00", 1), "line"),
    (lambda t: t.replace("order        = 0", "order        = zero", 1), "line"),
])
def test_a_damaged_file_is_one_format_error(two_mass_text, tmp_path, damage, where):
    _, text = two_mass_text
    path = tmp_path / "bad.SID_FEM"
    path.write_text(damage(text))
    with pytest.raises(FormatError, match=where):
        read_sid(path)
