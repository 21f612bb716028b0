"""The materials library (Tavares 2022 Tables 1-4, Fig. 17) and the Material object."""

import math
import subprocess
import sys

import numpy as np
import pytest

from breakdem import data, materials
from breakdem.materials import Material, MaterialError


def test_tables_have_every_row_with_its_source():
    # Table 1: 24 materials; Table 2: 7 n values; Table 3: 5 materials; Table 4: 26 materials
    for table, rows in ((1, 24), (2, 7), (3, 5), (4, 26)):
        content = data.read_table(table)
        assert len(content) == rows
        assert all(row["source"] == f"Tavares 2022, Table {table}" for row in content)


def test_table4_A_times_b_prime_column():
    """The printed A·b' equals A × b' within the rounding of the printed digits."""
    for row in data.read_table(4):
        A, b, printed = row["A_percent"], row["b_prime"], row["A_b_prime_percent"]
        decimals = lambda text: len(text.split(".")[1]) if "." in text else 0
        # b' printed to 3 decimals: its rounding (±0.0005) moves A·b' by A·0.0005; plus half a unit of
        # the last printed digit of the column itself (0.005, or 0.05 for "10.3")
        tolerance = float(A) * 0.5 * 10 ** -decimals(b) + 0.5 * 10 ** -decimals(printed)
        assert abs(float(A) * float(b) - float(printed)) <= tolerance + 1e-12, row["name"]


def test_table_values_spot_checks():
    t1 = {row["name"]: row for row in data.read_table(1)}
    assert (t1["Pedra Sul granulite"]["E_inf_J_kg"], t1["Pedra Sul granulite"]["d0_mm"],
            t1["Pedra Sul granulite"]["phi"]) == ("123", "0.91", "1.68")
    assert t1["Australia iron ore"]["specific_gravity"] == ""          # "Na: not available"
    granulite = materials.get("Pedra Sul granulite")
    assert granulite.E_inf == 123.0 and granulite.d0 == pytest.approx(0.91e-3) and granulite.phi == 1.68
    assert granulite.A == pytest.approx(0.475) and granulite.b_prime == 0.027
    assert granulite.D_star == pytest.approx(0.17e-3) and granulite.eta == 0.64
    assert granulite.density == pytest.approx(2790.0)


def test_the_fig17_case_is_a_ready_material_with_provenance():
    case = materials.fig17_case()
    m = case["material"]
    assert case["size_class_m"] == (0.0315, 0.0265)
    assert m.sigma == 0.90 and m.kappa == 4e-4
    assert m.provenance("sigma") == "Tavares 2022, Fig. 17 caption"
    assert m.provenance("E_inf") == "Tavares 2022, Table 1"
    assert m.provenance("A") == "Tavares 2022, Table 4"
    assert m.provenance("D_star") == "Tavares 2022, Table 3"
    assert m.provenance("dA").startswith("assumed") and m.provenance("lambda_").startswith("assumed")
    assert m.provenance("Emax_over_E50").startswith("default") and math.isinf(m.Emax_over_E50)
    assert m.provenance("tn_alpha") == "default (Tavares 2022, Table 2)"
    assert m.provenance("young_modulus") == "missing"


def test_lookup_ignores_case_and_accents_and_suggests_on_typos():
    assert materials.get("pedra sul GRANULITE").name == "Pedra Sul granulite"
    assert materials.get("Vigne syenite").name == "Vigné syenite"
    with pytest.raises(MaterialError, match="did you mean 'Pedra Sul granulite'"):
        materials.get("Pedra Sul granulit")
    with pytest.raises(MaterialError, match="unknown material"):
        materials.get("unobtainium")
    names = materials.list_materials()
    assert len(names) == len(set(names)) == 39 and "Pedra Sul granulite" in names


def test_missing_values_are_errors_naming_material_and_field():
    quartz = materials.get("Karlsruhe quartz")
    assert quartz.sigma is None          # Table 1 gives no σ: no silent guess
    with pytest.raises(MaterialError, match=r"'Karlsruhe quartz' has no value for sigma"):
        quartz.require("sigma")
    with pytest.raises(MaterialError, match="young_modulus"):
        quartz.require("E_inf", "young_modulus")
    assert quartz.require("E_inf") == 43.4


def test_overrides_record_their_source():
    m = materials.get("Pedra Sul granulite", young_modulus=70e9, poisson_ratio=0.25)
    assert m.young_modulus == 70e9 and m.provenance("young_modulus") == "user"
    assert m.provenance("E_inf") == "Tavares 2022, Table 1"
    m2 = m.with_values(source="lab test 2024", gamma=3.2)
    assert m2.gamma == 3.2 and m2.provenance("gamma") == "lab test 2024"
    with pytest.raises(MaterialError, match="did you mean 'gamma'"):
        m.with_values(gama=3.0)


def test_built_in_code_checks_every_value():
    m = Material(name="my rock", density=2650.0, young_modulus=60e9, poisson_ratio=0.2, sigma=0.8)
    assert m.provenance("density") == "user" and m.k == "consistent" and m.provenance("k").startswith("default")
    with pytest.raises(MaterialError) as error:
        Material(name="bad", density=-1.0, poisson_ratio=0.7, sigma="0.8", A=0.0)
    message = str(error.value)
    for field in ("density", "poisson_ratio", "sigma", "A"):      # all problems at once
        assert field in message
    with pytest.raises(MaterialError, match="tn_n"):
        Material(name="bad", tn_n=(2.0, 4.0), tn_alpha=(1.0,), tn_beta=(1.0, 1.0))


def test_from_toml(tmp_path):
    path = tmp_path / "rock.toml"
    path.write_text('name = "my granulite"\nbase = "Pedra Sul granulite"\n'
                    'young_modulus_Pa = 7.0e10\npoisson_ratio = 0.25\nd0_mm = 1.5\nA_percent = 50.0\n'
                    'gamma = 3.5\nEmax_over_E50 = inf\n[sources]\ngamma = "Tavares 2009, Fig. 8"\n')
    m = materials.from_toml(path)
    assert m.name == "my granulite" and m.d0 == pytest.approx(1.5e-3) and m.A == pytest.approx(0.5)
    assert m.provenance("d0") == f"file {path}" and m.provenance("gamma") == "Tavares 2009, Fig. 8"
    assert m.provenance("E_inf") == "Tavares 2022, Table 1" and m.sigma == 0.9
    standalone = tmp_path / "standalone.toml"
    standalone.write_text('[material]\nname = "x"\nsigma = 0.7\ntn_n = [2.0, 4.0]\ntn_alpha = [1.0, 1.1]\n'
                          'tn_beta = [5.0, 2.6]\n')
    s = materials.from_toml(standalone)
    assert s.tn_n == (2.0, 4.0) and s.E_inf is None
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nsigmaa = 0.7\ndensity_kg_m3 = "heavy"\n')
    with pytest.raises(MaterialError, match=r"did you mean 'sigma'.*density_kg_m3"):
        materials.from_toml(bad)
    with pytest.raises(MaterialError, match="does not exist"):
        materials.from_toml(tmp_path / "nope.toml")


def test_library_data_is_consistent_with_the_model():
    """Every library material that has the Eq. 10 parameters gives a finite, positive E50."""
    from breakdem.model import median_fracture_energy
    for name in materials.list_materials():
        m = materials.get(name)
        if m.E_inf is not None:
            e50 = median_fracture_energy(np.array([1e-3, 1e-2]), m.E_inf, m.d0, m.phi, stiffness_ratio=0.0)
            assert np.all(np.isfinite(e50)) and np.all(e50 > m.E_inf)


def test_model_and_materials_import_no_taichi():
    code = ("import sys, breakdem.model, breakdem.materials, breakdem.cli.model; "
            "sys.exit(1 if 'taichi' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
