"""nsm_core.assets: one place for every asset path, in a checkout and in an installed wheel."""

from __future__ import annotations

from nsm_core import assets


def test_every_shipped_asset_is_where_assets_says():
    for path in (assets.REGISTRY_PATH, assets.FRAMES_PATH, assets.BODY_DIR / "body.json",
                 assets.MODEL_DIR / "encoder.npz", assets.EXAMPLES_DIR / "tee.json"):
        assert path.is_file(), path
    assert assets.asset("examples", "tee.json") == assets.EXAMPLES_DIR / "tee.json"


def test_a_wheel_reads_its_bundled_copy_first(tmp_path, monkeypatch):
    pkg = tmp_path / "site-packages" / "nsm_core"
    (pkg / "_assets").mkdir(parents=True)
    monkeypatch.setattr(assets, "_PACKAGE", pkg)
    assert assets._root() == tmp_path / "site-packages" / "assets"  # no bundle: the checkout's
    (pkg / "_assets" / "panel_groups.json").write_text("{}")
    assert assets._root() == pkg / "_assets"


def test_no_module_computes_the_assets_folder_itself():
    from pathlib import Path

    import nsm_core

    root = Path(nsm_core.__file__).parent
    bad = [str(f.relative_to(root)) for f in root.rglob("*.py") if f.name != "assets.py"
           and any(s in f.read_text(encoding="utf-8") for s in ('/ "assets"', "/ 'assets'"))]
    assert not bad, bad
