"""Garment measurements at the body's landmarks (nsm_core.measurements)."""

from __future__ import annotations

import pytest

from nsm_core import templates
from nsm_core.body import body_landmarks
from nsm_core.measurements import garment_measurements
from nsm_core.pipeline import MODEL_DIR, GarmentModel


@pytest.fixture(scope="module")
def model() -> GarmentModel:
    """The shipped model."""
    if not (MODEL_DIR / "model.pt").exists():
        pytest.skip("no shipped model")
    return GarmentModel.from_assets(threads=1)


def measured(model, garment_type: str) -> dict:
    """{name: Measurement} of a type's default pattern."""
    mesh = model.mesh(templates.default_pattern(garment_type)).readout
    return {m.name: m for m in garment_measurements(mesh)}


def test_a_tee_has_lengths_girths_with_ease_and_sleeves(model):
    m = measured(model, "tee")
    lm = body_landmarks()
    assert 30 < m["Length, centre front"].value < 90
    assert 30 < m["Length, centre back"].value < 90
    chest = m["Chest girth"]
    assert chest.value > lm["chest"]["girth"] and chest.ease == pytest.approx(
        chest.value - lm["chest"]["girth"])
    assert m["Sleeve length (from the shoulder)"].value > 5
    assert "Inseam" not in m


def test_trousers_have_an_inseam_and_no_chest(model):
    m = measured(model, "pants_straight_sides")
    assert 40 < m["Inseam"].value < 85
    assert "Chest girth" not in m and "Hip girth" in m


def test_a_mesh_without_slot_ids_uses_the_documents_panel_groups():
    from nsm_core.drape import build_box_mesh
    from nsm_core.drape.transfer import readout_from_box
    from nsm_core.panels import slots_of

    p = templates.default_pattern("tee")
    flat = readout_from_box(build_box_mesh(p))  # slot ids −1, as a physics drape's
    groups = {n: a.group for n, a in slots_of(p).items()}
    plain = {m.name: m for m in garment_measurements(flat)}
    known = {m.name: m for m in garment_measurements(flat, panel_groups=groups)}
    assert "Sleeve length (from the shoulder)" not in plain  # no groups: no sleeves known
    assert known["Sleeve length (from the shoulder)"].value > 5
    # The sleeves reach down past chest height here: only the torso pieces are girthed.
    assert known["Chest girth"].value < plain["Chest girth"].value
