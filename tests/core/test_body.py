"""The committed T-pose body assets: frame, meshes, landmarks, signed distance (no anny needed)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

import nsm_core.body as body
from nsm_core.body import SDFGrid, body_landmarks, body_signed_distance, load_body
from nsm_core.errors import ModelFileError


def _clear_caches() -> None:
    body._load_mesh.cache_clear()
    body._load_landmarks.cache_clear()
    body.body_sdf_grid.cache_clear()


@pytest.fixture
def empty_body_dir(tmp_path, monkeypatch):
    """Point the loaders at an empty folder, with fresh caches before and after."""
    _clear_caches()
    monkeypatch.setattr(body, "BODY_DIR", tmp_path)
    yield tmp_path
    _clear_caches()


@pytest.fixture(scope="module")
def display() -> trimesh.Trimesh:
    return load_body("display")


@pytest.fixture(scope="module")
def landmarks() -> dict:
    return body_landmarks()


def _exact_distance(mesh: trimesh.Trimesh, point: np.ndarray) -> float:
    """Unsigned distance (cm) from one point (3,) to `mesh`, by brute force over every triangle."""
    tri = mesh.triangles
    closest = trimesh.triangles.closest_point(tri, np.repeat(point[None], len(tri), axis=0))
    return float(np.linalg.norm(closest - point, axis=1).min())


# --- frame -------------------------------------------------------------------------


def test_display_mesh_size_and_frame(display):
    v = display.vertices
    assert 12000 <= len(v) <= 14000
    assert display.is_watertight and display.volume > 0
    height = v[:, 1].max() - v[:, 1].min()
    assert 160.0 <= height <= 180.0
    assert abs(v[:, 1].min()) < 0.05  # feet on the floor
    assert abs(v[:, 0].max() + v[:, 0].min()) < 0.5  # symmetric about x = 0
    span_x, span_z = np.ptp(v[:, 0]), np.ptp(v[:, 2])
    assert span_x > 4.0 * span_z  # arms spread along x, thin along z


def test_body_faces_plus_z(display, landmarks):
    v = display.vertices
    head = np.array(landmarks["joints"]["head"])
    skull = v[v[:, 1] > head[1]]
    nose = skull[np.argmax(skull[:, 2])]
    assert abs(nose[0]) < 1.0  # the most forward point of the head is the nose, on the midline
    # The face reaches further in front of the head joint than the skull does behind it.
    assert skull[:, 2].max() - head[2] > head[2] - skull[:, 2].min()
    ankle_z = landmarks["joints"]["ankle_l"][2]
    feet = v[v[:, 1] < 4.0]
    # Toes point +z; the heels stick out only a little behind the ankles.
    assert feet[:, 2].max() - ankle_z > 2.0 * (ankle_z - feet[:, 2].min())


def test_arms_straight_out_along_x(display, landmarks):
    v = display.vertices
    j = landmarks["joints"]
    shoulder_y = j["shoulder_l"][1]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        for name in ("elbow", "wrist"):
            p = np.array(j[f"{name}_{side}"])
            assert sign * p[0] > 30.0
            assert abs(p[1] - shoulder_y) < 1.0  # horizontal
    arm = v[np.abs(v[:, 0]) > 30.0]
    assert np.abs(arm[:, 1] - shoulder_y).max() < 9.0
    assert landmarks["fingertip_x"] > 75.0
    assert 130.0 <= landmarks["shoulder_height"] <= 150.0


# --- collision mesh ----------------------------------------------------------------


def test_collision_mesh(display):
    col = load_body("collision")
    assert 7000 <= len(col.faces) <= 9000
    assert col.is_watertight and col.is_winding_consistent
    assert col.volume == pytest.approx(display.volume, rel=0.02)
    np.testing.assert_allclose(col.bounds, display.bounds, atol=1.5)
    # Decimation keeps the collision surface on the skin.
    assert np.abs(body_signed_distance(col.vertices)).max() < 1.5


def test_load_body_returns_independent_copies():
    a = load_body()
    a.vertices += 100.0
    b = load_body()
    assert b.vertices[:, 1].min() == pytest.approx(0.0, abs=0.05)


def test_load_body_bad_kind():
    with pytest.raises(ValueError):
        load_body("skeleton")  # type: ignore[arg-type]


# --- landmarks ---------------------------------------------------------------------


def test_landmarks_consistent(display, landmarks):
    lm = landmarks
    assert lm["units"] == "cm"
    assert lm["height"] == pytest.approx(display.vertices[:, 1].max(), abs=0.02)
    order = [
        lm["ankle_height"],
        lm["knee_height"],
        lm["crotch_height"],
        lm["hip"]["height"],
        lm["waist"]["height"],
        lm["chest"]["height"],
        lm["armpit_height"],
        lm["shoulder_height"],
        lm["height"],
    ]
    assert order == sorted(order) and order[0] > 0
    assert lm["armpit_height"] < lm["joints"]["shoulder_l"][1] < lm["shoulder_height"]
    assert 70.0 <= lm["crotch_height"] <= 90.0
    assert 75.0 <= lm["chest"]["girth"] <= 110.0
    assert 55.0 <= lm["waist"]["girth"] <= 95.0
    assert 85.0 <= lm["hip"]["girth"] <= 115.0
    assert lm["waist"]["girth"] < min(lm["chest"]["girth"], lm["hip"]["girth"])
    assert 28.0 <= lm["shoulder_width"] <= 45.0
    assert lm["elbow_x"] < lm["wrist_x"] < lm["fingertip_x"]
    for section in ("chest", "waist", "hip"):
        assert lm[section]["back_z"] < 0.0 < lm[section]["front_z"]


def test_landmarks_returns_copy():
    a = body_landmarks()
    a["height"] = -1.0
    a["joints"]["root"][0] = 99.0
    b = body_landmarks()
    assert b["height"] > 0 and b["joints"]["root"][0] != 99.0


# --- signed distance ---------------------------------------------------------------


def test_sdf_sign_at_chest(display, landmarks):
    chest = landmarks["chest"]
    centre = np.array([0.0, chest["height"], 0.5 * (chest["front_z"] + chest["back_z"])])
    front = np.array([0.0, chest["height"], chest["front_z"] + 30.0])
    d = body_signed_distance(np.stack([centre, front]))
    assert d.shape == (2,)
    assert d[0] < -5.0
    assert d[1] > 25.0
    assert d[1] == pytest.approx(_exact_distance(display, front), abs=0.5)


def test_sdf_matches_exact_distance(display):
    rng = np.random.default_rng(7)
    # Points near the skin (within ~6 cm, both sides), where the filter needs it right.
    idx = rng.choice(len(display.vertices), 40, replace=False)
    pts = display.vertices[idx] + display.vertex_normals[idx] * rng.uniform(-3.0, 6.0, (40, 1))
    d = body_signed_distance(pts)
    exact = np.array([_exact_distance(display, p) for p in pts])
    np.testing.assert_allclose(np.abs(d), exact, atol=0.75)
    # Skin vertices themselves read about zero.
    assert np.abs(body_signed_distance(display.vertices)).max() < 1.0


def test_sdf_outside_grid_and_shapes():
    far = np.array([[0.0, 90.0, 1000.0], [5000.0, 0.0, 0.0]])
    d = body_signed_distance(far)
    assert (d > 900.0).all()
    assert d[0] == pytest.approx(1000.0 - 20.0, abs=15.0)
    with pytest.raises(ValueError):
        body_signed_distance(np.zeros((4, 2)))
    assert body_signed_distance(np.zeros((0, 3))).shape == (0,)


def test_sdf_fast_for_10k_points(display):
    rng = np.random.default_rng(0)
    pts = rng.uniform(display.bounds[0] - 20.0, display.bounds[1] + 20.0, (10_000, 3))
    body_signed_distance(pts[:10])  # load and cache the grid first
    t = time.perf_counter()
    d = body_signed_distance(pts)
    assert time.perf_counter() - t < 0.5
    assert d.shape == (10_000,) and np.isfinite(d).all()


def test_sdf_grid_on_a_sphere():
    """Trilinear reading of an analytic grid, and the int16 round trip of the saved form."""
    spacing, r = 1.0, 10.0
    ax = np.arange(-15.0, 15.0 + spacing, spacing)
    x, y, z = np.meshgrid(ax, ax, ax, indexing="ij")
    values = (np.sqrt(x**2 + y**2 + z**2) - r).astype(np.float32)
    grid = SDFGrid(origin=np.array([-15.0] * 3), spacing=spacing, values=values)
    back = SDFGrid.from_arrays(grid.to_arrays())
    rng = np.random.default_rng(1)
    pts = rng.uniform(-14.0, 14.0, (2000, 3))
    pts = pts[np.abs(np.linalg.norm(pts, axis=1) - r) < 4.0]  # away from the kink at the centre
    exact = np.linalg.norm(pts, axis=1) - r
    np.testing.assert_allclose(back(pts), exact, atol=0.1)
    assert back(np.array([[0.0, 0.0, 0.0]]))[0] == pytest.approx(-r, abs=0.1)
    assert back(np.array([[15.0, 15.0, 15.0]]))[0] == pytest.approx(np.sqrt(3) * 15.0 - r, abs=0.01)


# --- asset errors ------------------------------------------------------------------


def test_missing_assets_raise_model_file_error(empty_body_dir):
    with pytest.raises(ModelFileError, match="missing"):
        load_body("collision")
    with pytest.raises(ModelFileError):
        body_landmarks()
    with pytest.raises(ModelFileError):
        body_signed_distance(np.zeros((1, 3)))


def test_corrupt_assets_raise_model_file_error(empty_body_dir):
    for name in ("body_display.ply", "body_sdf.npz", "body.json"):
        (empty_body_dir / name).write_bytes(b"ply\nformat garbage\n\x00\x01")
    with pytest.raises(ModelFileError) as err:
        load_body("display")
    assert err.value.path == empty_body_dir / "body_display.ply"
    with pytest.raises(ModelFileError):
        body_signed_distance(np.zeros((1, 3)))
    with pytest.raises(ModelFileError):
        body_landmarks()


def test_reading_the_body_does_not_import_anny():
    code = (
        "import sys, nsm_core.body as b; b.load_body(); b.body_landmarks();"
        " b.body_signed_distance([[0, 90, 0]]); print('anny' in sys.modules)"
    )
    repo = Path(body.__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=repo
    )
    assert out.stdout.strip() == "False"
