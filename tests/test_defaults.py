"""`samara defaults`: the table of every configuration key, as text and as JSON."""
from __future__ import annotations

import json

from samara_mj.cli import main
from samara_mj.core.config import KEYS


def test_defaults_lists_every_key_with_its_unit_and_reason(capsys):
    assert main(["defaults", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["keys"]
    assert [r["key"] for r in rows] == [k for k in KEYS if k not in
                                       ("centerbody.mass_lbm", "centerbody.diameter_in",
                                        "centerbody.height_in", "centerbody.inertia_xy_lb_in2",
                                        "centerbody.inertia_z_lb_in2", "wing.span_in",
                                        "wing.chord_in", "wing.tip_mass_lbm",
                                        "wing.tip_cg_pct_chord")]
    by_key = {r["key"]: r for r in rows}
    assert by_key["model.cord_stiffness_lb_ft"]["unit"] == "lbf/ft"
    assert all(r["reason"] for r in rows)
    assert main(["defaults"]) == 0
    assert "| `model.kinematics` | `\"paper\"` |" in capsys.readouterr().out
