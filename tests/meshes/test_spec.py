"""Spec files: the presets load; bad fields are one-line errors naming the file and the field."""

import os
import tomllib

import pytest

from meshes.outlines import axle_length, part_outlines, tread_profile
from meshes.profile import polygon, revolution_properties
from meshes.spec import SPEC_DIR, load_preset, parse_spec
from wheelflex.cli import main
from wheelflex.errors import InputError


@pytest.mark.parametrize("name", ["standard", "locomotive", "freight"])
def test_presets_load_with_realistic_dimensions(name):
    spec = load_preset(name)
    journal = next(s for s in spec.axle.sections if s.name == "journal")
    assert 0.12 <= journal.diameter <= 0.17
    assert 2.0 < axle_length(spec.axle) < 2.5
    parts = {o.name for o in part_outlines(spec)}
    assert {"axle", "wheel_left", "wheel_right"} <= parts
    assert ("gear" in parts) == (name == "locomotive")
    assert any(p.startswith("disc_") for p in parts) == (name == "standard")


def test_standard_preset_layout():
    spec = load_preset("standard")
    assert spec.gauge == 1.435
    assert 2 * spec.rolling_circle_y == pytest.approx(1.500)  # nominal rolling circles
    assert 2 * spec.flange_back_y == pytest.approx(1.360)  # back-to-back
    assert spec.axle.bore_diameter > 0


def preset_data(name="standard"):
    with open(SPEC_DIR / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def error_of(data, tmp_path=None):
    with pytest.raises(InputError) as info:
        parse_spec(data, "spec.toml", base=tmp_path)
    return str(info.value)


def test_missing_dimension():
    data = preset_data()
    del data["wheel"]["rim_width"]
    assert error_of(data) == "spec.toml: wheel.rim_width: missing"


def test_negative_dimension():
    data = preset_data()
    data["axle"]["sections"][2]["diameter"] = -0.2
    assert error_of(data) == "spec.toml: axle.sections[2].diameter: must be positive, got -0.2"


def test_wheels_that_overlap_the_discs():
    data = preset_data()
    data["discs"][0]["position"] = 0.62
    assert "overlaps wheel_left" in error_of(data)
    assert "discs[0]" in error_of(data)


def test_bore_larger_than_the_journal():
    data = preset_data()
    data["axle"]["bore_diameter"] = 0.14
    assert error_of(data).startswith("spec.toml: axle.bore_diameter: bore 0.14 m is not smaller")


def test_unknown_profile_file(tmp_path):
    data = preset_data()
    data["wheel"]["profile"] = "S1002.csv"
    assert "wheel.profile: no such profile file" in error_of(data, tmp_path)


def test_misspelt_field():
    data = preset_data()
    data["wheel"]["diamter"] = 0.92
    assert error_of(data) == "spec.toml: wheel.diamter: unknown field (a misspelling?)"


def test_tabulated_profile_reproduces_the_coned_one(tmp_path):
    """A CSV of the built-in coned tread (as y, z from the rolling circle) gives the same wheel
    (up to the flange fillets a polyline does not have)."""
    spec = load_preset("freight")
    points, _ = tread_profile(spec.wheel, spec.mesh.tread_band, "test")
    r0, tc = spec.wheel.diameter / 2, spec.wheel.rolling_circle
    csv = tmp_path / "coned.csv"
    csv.write_text("y,z\n" + "".join(f"{float(tc - t)!r},{float(r - r0)!r}\n" for t, r in points))
    data = preset_data("freight")
    data["wheel"]["profile"] = "coned.csv"
    tabulated = parse_spec(data, str(tmp_path / "spec.toml"), base=tmp_path)

    def wheel_volume(s):
        o = next(o for o in part_outlines(s) if o.name == "wheel_left")
        return revolution_properties(polygon(list(o.segments)), 1.0).volume, {seg.label for seg in o.segments}

    v_coned, labels_coned = wheel_volume(spec)
    v_tab, labels_tab = wheel_volume(tabulated)
    assert labels_tab >= {"tread_band", "flange", "tread"}
    assert v_tab == pytest.approx(v_coned, rel=2e-3)  # the coned one has its flange fillets


def test_bad_csv_profile_row_is_named(tmp_path):
    (tmp_path / "p.csv").write_text("y,z\n0.07,0.028\nabc,1\n")
    data = preset_data()
    data["wheel"]["profile"] = "p.csv"
    assert "row 3" in error_of(data, tmp_path)


@pytest.mark.parametrize("edit, field", [
    (lambda d: d["wheel"].pop("diameter"), "wheel.diameter"),
    (lambda d: d["axle"].update(bore_diameter=0.2), "axle.bore_diameter"),
])
def test_cli_bad_spec_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, edit, field):
    data = preset_data()
    edit(data)
    spec = tmp_path / "bad.toml"
    spec.write_text(_to_toml(data))
    out = tmp_path / "w.msh"
    code = main(["mesh", str(spec), "-o", str(out), "--json", str(tmp_path / "s.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and f"bad.toml: {field}:" in err
    assert os.listdir(tmp_path) == ["bad.toml"]


def test_cli_unknown_preset(capsys):
    assert main(["mesh", "--preset", "tram", "-o", "x.msh"]) == 2
    assert "no preset 'tram' (presets: freight, locomotive, standard)" in capsys.readouterr().err


def _to_toml(data, prefix=""):
    """Just enough TOML writing for these specs (tables, arrays of tables, inline values)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v) and k == "discs":
            for item in v:
                lines.append(f"\n[[{prefix}{k}]]")
                lines += [f"{a} = {value(b)}" for a, b in item.items()]
        else:
            lines.append(f"{k} = {value(v)}")
    for k, v in tables:
        lines.append(f"\n[{prefix}{k}]")
        lines += [f"{a} = {value(b)}" for a, b in v.items()]
    return "\n".join(lines) + "\n"
