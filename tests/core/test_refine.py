"""The fast physics refine (nsm_core.drape.refine, `nsm drape --init`): the short schedule,
its start from an NSM mesh or an exported OBJ, and the command.

Coarse cloth (4 cm edges) on the project body keeps each drape to a second or two.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from nsm_core import templates
from nsm_core.drape import DrapeConfig, DrapeError, build_box_mesh, drape_pattern
from nsm_core.drape.refine import (
    REFINE_SECONDS,
    refine_config,
    refine_from_readout,
    start_from_file,
)
from nsm_core.drape.transfer import readout_from_box
from nsm_core.export import export_obj

EDGE = 4.0


@pytest.fixture(scope="module")
def skirt():
    return templates.default_pattern("skirt_2_panels")


@pytest.fixture(scope="module")
def at_rest(skirt):
    """A from-scratch drape of the skirt, fallen onto the body (at 4 cm edges its seams
    stay a little wider than the drape filter allows: the tests judge the geometry)."""
    res = drape_pattern(skirt, edge_length=EDGE, sim_seconds=1.5)
    assert not res.exploded and res.quality.figures["penetrating_share"] < 0.02
    return res


def test_the_refine_schedule_is_short_and_keeps_the_cloth():
    base = DrapeConfig(self_collision=True, device="cpu", contact_ke=5e2)
    cfg = refine_config(base)
    assert cfg.fps == 30.0 and cfg.sim_seconds == REFINE_SECONDS <= 1.5
    assert cfg.settle_share == pytest.approx(0.015)
    assert cfg.self_collision and cfg.contact_ke == 5e2  # the same cloth and contact
    assert base.fps == 60.0  # the base is not changed


def test_a_drape_from_a_start_mesh_runs_the_refine_schedule(skirt):
    box = build_box_mesh(skirt, edge_length=EDGE)
    res = drape_pattern(skirt, edge_length=EDGE, init_mesh=box.vertices, sim_seconds=0.2,
                        check=False)
    assert res.frames == 6  # 0.2 s at the refine's 30 fps (a drape from scratch: 60 fps)


def test_a_refine_from_a_draped_garment_starts_there_and_stays_near(skirt, at_rest):
    start = readout_from_box(at_rest.box, at_rest.positions)
    cfg = refine_config()
    cfg.sim_seconds = 0.4
    cfg.push_out = False  # (on: the vertices touching the waist start 0.5 cm out)
    res = refine_from_readout(skirt, start, config=cfg, edge_length=EDGE)
    np.testing.assert_allclose(res.initial, at_rest.positions, atol=1e-6)
    assert res.frames <= 12 and not res.exploded
    assert np.percentile(np.linalg.norm(res.positions - at_rest.positions, axis=1), 95) < 3.0


def test_an_exported_obj_starts_the_refine_where_it_was(skirt, at_rest, tmp_path):
    box = at_rest.box
    obj = tmp_path / "nsm.obj"
    export_obj(readout_from_box(box, at_rest.positions), obj)
    start = start_from_file(obj, box)
    # Through the OBJ's panel groups and UVs back onto the cloth mesh's own vertices.
    np.testing.assert_allclose(start, at_rest.positions, atol=1e-3)
    drape = tmp_path / "drape.obj"
    at_rest.save(drape)  # box-mesh vertex order: read as it is
    np.testing.assert_allclose(start_from_file(drape, box), at_rest.positions, atol=1e-4)
    tee = build_box_mesh(templates.default_pattern("tee"), edge_length=EDGE)
    export_obj(readout_from_box(tee), obj)
    with pytest.raises(DrapeError, match="another pattern"):
        start_from_file(obj, box)


def test_nsm_drape_init(skirt, at_rest, tmp_path, capsys):
    from nsm_core.drape.cli import add_commands
    from nsm_core.pattern.io import save_pattern

    parser = argparse.ArgumentParser(prog="nsm")
    add_commands(parser.add_subparsers(dest="command", required=True))
    pattern = tmp_path / "skirt.json"
    save_pattern(skirt, pattern)
    obj = tmp_path / "nsm.obj"
    export_obj(readout_from_box(at_rest.box, at_rest.positions), obj)
    out = tmp_path / "refined.obj"
    args = parser.parse_args(["drape", str(pattern), "--init", str(obj), "--out", str(out),
                              "--edge-length", str(EDGE), "--seconds", "0.3", "--json"])
    code = args.func(args)
    fig = json.loads(capsys.readouterr().out)
    assert code == (0 if fig["accepted"] else 1)  # exit 1: the filter rejected the drape
    assert fig["init"] == str(obj) and out.is_file()
    assert fig["sim_seconds"] == pytest.approx(0.3, abs=0.02)  # --seconds caps the refine
    # From the shipped model's prediction, a few frames.
    args = parser.parse_args(["drape", str(pattern), "--init", "nsm", "--out", str(out),
                              "--edge-length", str(EDGE), "--seconds", "0.1", "--json"])
    assert args.func(args) in (0, 1)  # (0.1 s may not be enough to pass the filter)
    fig = json.loads(capsys.readouterr().out)
    assert fig["init"] == "nsm" and fig["sim_seconds"] == pytest.approx(0.1, abs=0.02)
    bad = parser.parse_args(["drape", str(pattern), "--init", str(tmp_path / "none.obj"),
                             "--out", str(out)])
    assert bad.func(bad) == 2
    assert "cannot read mesh" in capsys.readouterr().err


def test_nsm_drape_places_a_pattern_from_another_body_on_ours(tmp_path, capsys):
    """A file in another body's frame (a Korosteleva tee sits ~1 m lower in ours) is placed
    as the app's physics places it, not draped down at the feet."""
    import trimesh

    from nsm_core.drape.cli import add_commands
    from nsm_core.pattern.io import save_pattern

    tee = templates.default_pattern("tee")
    for p in tee.panels.values():
        p.translation = p.translation + np.array([0.0, -100.0, 0.0])
    path = tmp_path / "low_tee.json"
    save_pattern(tee, path)
    parser = argparse.ArgumentParser(prog="nsm")
    add_commands(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "tee.obj"
    args = parser.parse_args(["drape", str(path), "--out", str(out), "--edge-length",
                              str(EDGE), "--seconds", "0.2", "--json"])
    args.func(args)
    fig = json.loads(capsys.readouterr().out)
    assert fig["placement"]["moved"] and fig["placement"]["translation_cm"][1] == \
        pytest.approx(100.0, abs=0.5)
    top = trimesh.load(out, process=False, force="mesh").vertices[:, 1].max()
    assert top > 130.0  # at the shoulders (side neck 145 cm), not around the shins


def test_nsm_drape_profile_takes_the_datasets_cloth_schedule_and_rules(skirt, at_rest,
                                                                        tmp_path, capsys):
    from nsm_core.drape.cli import add_commands, drape_options
    from nsm_core.drape.profiles import V2_STRETCH_KE, drape_settings
    from nsm_core.drape.refine import REFINE_FPS, REFINE_SECONDS
    from nsm_core.drape.sim import DrapeConfig
    from nsm_core.pattern.io import save_pattern

    parser = argparse.ArgumentParser(prog="nsm")
    add_commands(parser.add_subparsers(dest="command", required=True))
    pattern = tmp_path / "skirt.json"
    save_pattern(skirt, pattern)

    def opts(*extra):
        return drape_options(parser.parse_args(["drape", str(pattern), "--out", "x.obj",
                                                *extra]))

    cfg, th = opts()
    assert cfg == DrapeConfig() and th is None  # the plain drape, as before
    cfg, th = opts("--profile", "v2")
    want, want_th = drape_settings("v2")
    assert cfg == want and th == want_th and cfg.self_collision and cfg.pre_seconds > 0
    cfg, _ = opts("--profile", "v2", "--init", "nsm")  # v2's cloth on the refine schedule
    assert cfg.stretch_ke == V2_STRETCH_KE and cfg.self_collision
    assert (cfg.sim_seconds, cfg.fps) == (REFINE_SECONDS, REFINE_FPS)
    cfg, _ = opts("--profile", "v1", "--seconds", "0.5", "--fps", "30")
    assert (cfg.sim_seconds, cfg.fps) == (0.5, 30.0)
    # A refine of a few frames with v2's physics says which profile it ran.
    obj = tmp_path / "start.obj"
    export_obj(readout_from_box(at_rest.box, at_rest.positions), obj)
    out = tmp_path / "v2.obj"
    args = parser.parse_args(["drape", str(pattern), "--init", str(obj), "--out", str(out),
                              "--edge-length", str(EDGE), "--seconds", "0.1", "--profile",
                              "v2", "--json"])
    assert args.func(args) in (0, 1)
    fig = json.loads(capsys.readouterr().out)
    assert fig["profile"] == "v2" and out.is_file()
    assert fig["sim_seconds"] == pytest.approx(0.1, abs=0.04)
