"""Model files: round trip, and missing, truncated, mismatched or malicious files refused."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from nsm_core.errors import ModelFileError
from nsm_core.model import (
    Decoder,
    DecoderConfig,
    load_decoder,
    save_decoder,
)
from nsm_core.panels import load_registry

torch.set_num_threads(1)  # the CPUs are shared: one thread is faster and steadier


# ---- model files --------------------------------------------------------------------------

def _saved(tmp_path: Path) -> tuple[Decoder, Path]:
    torch.manual_seed(1)
    model = Decoder(DecoderConfig(res=32, hidden=64, channels=(32, 16))).eval()
    path = tmp_path / "model.pt"
    save_decoder(model, path, load_registry().slot_names, epoch=3)
    return model, path


def test_model_file_round_trip(tmp_path):
    model, path = _saved(tmp_path)
    back = load_decoder(path, expect={"res": 32})
    g = torch.randn(1, 130)
    with torch.no_grad():
        torch.testing.assert_close(back(g, torch.tensor([0]), torch.tensor([3])),
                                   model(g, torch.tensor([0]), torch.tensor([3])))
    assert not back.training
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.pt"]  # no temp left


def test_missing_truncated_and_mismatched_model_files(tmp_path):
    _, path = _saved(tmp_path)
    with pytest.raises(ModelFileError, match="no such") as ei:
        load_decoder(tmp_path / "nope.pt")
    assert ei.value.path == tmp_path / "nope.pt"
    cut = tmp_path / "cut.pt"
    cut.write_bytes(path.read_bytes()[:400])
    with pytest.raises(ModelFileError, match="truncated") as ei:
        load_decoder(cut)
    assert "cut.pt" in str(ei.value)
    with pytest.raises(ModelFileError, match="res=32"):
        load_decoder(path, expect={"res": 64})
    obj = torch.load(path, weights_only=True)
    obj["decoder_config"]["hidden"] = 128  # the weights are for hidden=64
    bad = tmp_path / "bad.pt"
    torch.save(obj, bad)
    with pytest.raises(ModelFileError, match="architecture"):
        load_decoder(bad)
    obj["decoder_config"]["res"] = 100
    torch.save(obj, bad)
    with pytest.raises(ModelFileError, match="decoder_config"):
        load_decoder(bad)
    torch.save({"format": "something-else", "version": 1}, bad)
    with pytest.raises(ModelFileError, match="not an nsm-decoder"):
        load_decoder(bad)
    obj = torch.load(path, weights_only=True)
    obj["slots"] = obj["slots"][:-1]
    torch.save(obj, bad)
    with pytest.raises(ModelFileError, match="slots"):
        load_decoder(bad)


class _Evil:
    """Unpickling this would create a file: proof that code ran."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_malicious_pickle_is_refused_without_running(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"format": "nsm-decoder", "version": 1, "payload": _Evil(marker)}, path)
    assert not marker.exists()
    with pytest.raises(ModelFileError, match="refused") as ei:
        load_decoder(path)
    assert not marker.exists()
    assert ei.value.path == path
