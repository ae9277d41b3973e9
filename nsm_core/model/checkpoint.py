"""Model files: atomic writes, `torch.load(weights_only=True)`, typed errors.

Two kinds, both plain dicts of tensors and JSON-like values (no pickled classes, so the
weights-only unpickler reads them and refuses anything else):
- `model.pt`: {"format": "nsm-decoder", "version", "decoder_config", "state_dict",
  "slots", "epoch", "encoder_digest"} — what inference needs, with the run's encoder.npz
  and uv_frames.json (`encoder_digest`: `PCAEncoder.digest()` of the encoder D was
  trained against; files before it have none);
- `checkpoint.pt`: {"format": "nsm-checkpoint", "version", "epoch", "model",
  "optimizer", "train_config", "decoder_config", "history", "slots"} — to resume.
"""

from __future__ import annotations

import os
import pickle
import zipfile
from pathlib import Path
from typing import TypeVar

import torch

from ..errors import ModelFileError
from ..fileio import atomic_open
from .decoder import Decoder, DecoderConfig

M = TypeVar("M", bound=torch.nn.Module)

DECODER_FORMAT = "nsm-decoder"
CHECKPOINT_FORMAT = "nsm-checkpoint"
VERSION = 1


def save_atomic(obj: dict, path: str | os.PathLike) -> None:
    """torch.save via a temp file in the same folder + rename: a kill leaves the old file."""
    with atomic_open(path) as f:
        torch.save(obj, f)


def read_model_file(path: str | os.PathLike, fmt: str) -> dict:
    """The dict in a model file of format `fmt`, loaded weights-only; ModelFileError otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(path, "no such model file")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        # The weights-only unpickler refuses globals it does not know: code, not weights.
        raise ModelFileError(path, "refused: the file holds pickled objects other than "
                                   f"tensors and plain values ({str(exc).splitlines()[0]})"
                             ) from None
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile,
            AttributeError, ImportError, IndexError, KeyError) as exc:
        raise ModelFileError(path, f"truncated or not a torch model file "
                                   f"({type(exc).__name__}: {str(exc).splitlines()[0]})"
                             ) from None
    if not isinstance(obj, dict) or obj.get("format") != fmt:
        got = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
        raise ModelFileError(path, f"not an {fmt} file (format {got!r})")
    if obj.get("version") != VERSION:
        raise ModelFileError(path, f"{fmt} version {obj.get('version')}, this code reads "
                                   f"{VERSION}")
    return obj


def decoder_config_from(path: Path, d: object) -> DecoderConfig:
    """DecoderConfig from a file's dict; ModelFileError when it is not one."""
    if not isinstance(d, dict):
        raise ModelFileError(path, "no decoder_config in the file")
    try:
        return DecoderConfig(**d)
    except (TypeError, ValueError) as exc:
        raise ModelFileError(path, f"bad decoder_config ({exc})") from None


def build_decoder(path: Path, config: DecoderConfig, state: object) -> Decoder:
    """A Decoder of `config` with the weights `state`; ModelFileError on any mismatch."""
    return load_weights(path, Decoder(config), state)


def load_weights(path: Path, model: M, state: object) -> M:
    """`model` with the weights `state` (strict); ModelFileError on any mismatch."""
    if not isinstance(state, dict):
        raise ModelFileError(path, "no state_dict in the file")
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = " ".join(str(exc).split())[:300]
        raise ModelFileError(path, f"weights do not match the architecture ({first})"
                             ) from None
    return model


def load_decoder(path: str | os.PathLike, expect: dict | None = None) -> Decoder:
    """Decoder D from a `model.pt` (eval mode). `expect` {field: value} checks the config
    (e.g. {"res": 64}); a missing, truncated, unsafe or mismatched file raises ModelFileError."""
    return read_decoder(path, expect)[0]


def read_decoder(path: str | os.PathLike, expect: dict | None = None
                 ) -> tuple[Decoder, dict]:
    """(D in eval mode, the file's other entries: epoch, encoder_digest (None in files
    from before it), slots) of a `model.pt`, from one read; errors as `load_decoder`."""
    path = Path(path)
    obj = read_model_file(path, DECODER_FORMAT)
    cfg = decoder_config_from(path, obj.get("decoder_config"))
    for k, v in (expect or {}).items():
        if getattr(cfg, k, None) != v:
            raise ModelFileError(path, f"the model has {k}={getattr(cfg, k, None)!r}, "
                                       f"expected {v!r}")
    check_slots(path, obj.get("slots"))
    meta = {"epoch": obj.get("epoch"), "slots": obj.get("slots"),
            "encoder_digest": obj.get("encoder_digest")}
    return build_decoder(path, cfg, obj.get("state_dict")).eval(), meta


def check_slots(path: Path, slots: object) -> None:
    """ModelFileError unless a file's slot list is the registry's (the embedding rows)."""
    from ..panels import load_registry

    names = load_registry().slot_names
    if slots != names:
        got = f"{len(slots)} slots" if isinstance(slots, list) else repr(slots)
        raise ModelFileError(path, f"the model's slots ({got}) are not the registry's "
                                   f"{len(names)} slots")


def save_decoder(model: Decoder, path: str | os.PathLike, slots: list[str], epoch: int,
                 encoder_digest: str | None = None) -> None:
    """Write `model.pt` atomically; `encoder_digest`: `PCAEncoder.digest()` of the encoder
    D was trained against (a quality model must share it with the live one)."""
    obj = {"format": DECODER_FORMAT, "version": VERSION,
           "decoder_config": model.config.to_dict(), "state_dict": model.state_dict(),
           "slots": list(slots), "epoch": int(epoch)}
    if encoder_digest is not None:
        obj["encoder_digest"] = str(encoder_digest)
    save_atomic(obj, path)
