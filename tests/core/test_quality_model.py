"""The quality model (`model_128.pt` beside `model.pt`): it shares the folder's encoder,
frames and design space, a decoder trained against another encoder is refused, and
`nsm export --quality` picks it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from nsm_core import templates
from nsm_core.encoding import PCAEncoder
from nsm_core.errors import ModelFileError
from nsm_core.model.checkpoint import read_decoder, save_decoder
from nsm_core.model.decoder import Decoder, DecoderConfig
from nsm_core.panels import load_registry
from nsm_core.pipeline import QUALITY_FILE, GarmentModel
from nsm_core.uv.frames import load_frames, save_frames

torch.set_num_threads(1)


def _patterns(seed: int, n: int = 4) -> list:
    rng = np.random.default_rng(seed)
    return [templates.sample(t, rng) for t in ("tee", "skirt_2_panels", "pants_straight_sides")
            for _ in range(n)]


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A model folder: encoder, frames, a 32² live decoder and a 64² quality decoder
    (smaller than the real 64² / 128², the same roles), both recording the encoder."""
    root = tmp_path_factory.mktemp("model")
    enc = PCAEncoder().fit(_patterns(0))
    enc.save(root / "encoder.npz")
    save_frames(load_frames(), root / "uv_frames.json")
    names = load_registry().slot_names
    torch.manual_seed(0)
    save_decoder(Decoder(DecoderConfig(res=32, channels=(32, 16))), root / "model.pt", names, 0,
                 enc.digest())
    save_decoder(Decoder(DecoderConfig(res=64, channels=(32, 16))), root / QUALITY_FILE, names,
                 0, enc.digest())
    return root


def test_the_encoder_digest_survives_a_file_round_trip_and_tells_encoders_apart(tmp_path):
    enc = PCAEncoder().fit(_patterns(0))
    enc.save(tmp_path / "a.npz")
    again = PCAEncoder.load(tmp_path / "a.npz")
    assert again.digest() == enc.digest()
    enc.save(tmp_path / "b.npz")  # another write: other zip timestamps, same encoder
    assert PCAEncoder.load(tmp_path / "b.npz").digest() == enc.digest()
    assert PCAEncoder().fit(_patterns(1)).digest() != enc.digest()


def test_the_quality_model_shares_the_live_models_encoder_frames_and_space(folder):
    live = GarmentModel.from_run(folder)
    assert live.res == 32 and GarmentModel.has_quality(folder)
    q = GarmentModel.quality_from_run(folder, live)
    assert q is not None and q.res == 64
    assert q.encoder is live.encoder and q.frames is live.frames
    pattern = _patterns(5, 1)[0]
    res = q.mesh(pattern)
    assert len(res.readout.mesh.vertices) > 0 and np.isfinite(res.readout.mesh.vertices).all()
    assert np.array_equal(res.gamma, live.mesh(pattern).gamma)  # one γ for both
    # Without the live model at hand it reads the folder's own files.
    assert GarmentModel.quality_from_run(folder).encoder.digest() == live.encoder.digest()


def test_no_quality_file_means_no_quality_model(folder, tmp_path):
    for name in ("encoder.npz", "uv_frames.json", "model.pt"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    assert GarmentModel.quality_from_run(tmp_path) is None
    assert not GarmentModel.has_quality(tmp_path)
    assert GarmentModel.for_export(tmp_path, "auto").res == 32
    with pytest.raises(ModelFileError, match="no quality model"):
        GarmentModel.for_export(tmp_path, "always")


def test_a_quality_decoder_of_another_encoder_is_refused(folder, tmp_path):
    for name in ("encoder.npz", "uv_frames.json", "model.pt"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    other = PCAEncoder().fit(_patterns(1))
    names = load_registry().slot_names
    d = Decoder(DecoderConfig(res=64, channels=(32, 16)))
    save_decoder(d, tmp_path / QUALITY_FILE, names, 0, other.digest())
    with pytest.raises(ModelFileError, match="trained against another encoder"):
        GarmentModel.quality_from_run(tmp_path)
    save_decoder(d, tmp_path / QUALITY_FILE, names, 0)  # a file that does not say
    assert read_decoder(tmp_path / QUALITY_FILE)[1]["encoder_digest"] is None
    with pytest.raises(ModelFileError, match="does not say which encoder"):
        GarmentModel.quality_from_run(tmp_path)


def test_export_meshes_with_the_quality_model_unless_told_not_to(folder, tmp_path, capsys):
    from nsm_core.cli import main
    from nsm_core.pattern.io import save_pattern

    src = tmp_path / "tee.json"
    save_pattern(_patterns(5, 1)[0], src)
    got = {}
    for quality in ("auto", "always", "never"):
        out = tmp_path / f"{quality}.obj"
        rc = main(["export", str(src), "--out", str(out), "--model", str(folder),
                   "--quality", quality, "--physics", "never", "--json"])
        assert rc == 0 and out.is_file()
        got[quality] = json.loads(capsys.readouterr().out)["res"]
    assert got == {"auto": 64, "always": 64, "never": 32}


def test_training_records_the_encoder_in_the_model_file(dataset_dir, tmp_path):
    from nsm_core.model.train import train

    from .test_training import _cfg

    run = tmp_path / "run"
    train(_cfg(dataset_dir, run, epochs=1), progress=False, log=lambda s: None)
    meta = read_decoder(run / "model.pt")[1]
    assert meta["encoder_digest"] == PCAEncoder.load(run / "encoder.npz").digest()
