"""`nsm pattern validate | info` exit codes and output."""

from __future__ import annotations

import json

from nsm_core.cli import main
from nsm_core.pattern import save_pattern

from .patterns import two_squares


def test_validate_ok_and_bad(tmp_path, capsys):
    good = tmp_path / "good.json"
    save_pattern(two_squares(), good)
    assert main(["pattern", "validate", str(good)]) == 0
    bad_pat = two_squares()
    bad_pat.panels["a"].vertices[0, 0] = float("nan")
    bad_pat.panels["b"].edges[1].end = 9
    bad = tmp_path / "bad.json"
    save_pattern(bad_pat, bad)
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    capsys.readouterr()
    assert main(["pattern", "validate", str(good), str(bad), str(broken)]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert any("good.json: ok" in ln for ln in lines)
    bad_lines = [ln for ln in lines if ln.startswith(str(bad))]
    assert len(bad_lines) == 2 and all("error:" in ln for ln in bad_lines)
    assert "panel 'a'" in bad_lines[0] and "panel 'b', edge 1" in bad_lines[1]
    assert any(ln.startswith(str(broken)) and "not valid JSON" in ln for ln in lines)


def test_info_json_on_reference(reference_dir, capsys):
    path = reference_dir / "templates/basic_tee/tee.json"
    assert main(["pattern", "info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["registry_type"] == "tee"
    assert info["groups"] == ["shirt", "sleeves"]
    assert info["slots"]["front"] == {"slot": "shirt_front", "group": "shirt"}
    assert len(info["stitches"]) == 12 and info["unsupported_panels"] == []
    front = next(p for p in info["panels"] if p["name"] == "front")
    assert len(front["edges"]) == 9 and all(e["length_cm"] > 0 for e in front["edges"])


def test_info_names_unsupported_panels(tmp_path, capsys):
    path = tmp_path / "sq.json"
    save_pattern(two_squares(), path)
    assert main(["pattern", "info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["unsupported_panels"] == ["a", "b"] and info["slots"] == {}
    assert main(["pattern", "info", str(path)]) == 0
    assert "unsupported" in capsys.readouterr().out
