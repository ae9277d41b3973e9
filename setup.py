"""Package list for setuptools (the rest of the metadata is in pyproject.toml).

`assets/` (body, slot registry, UV frames, model weights, example garments) lives beside
the packages in a checkout; a wheel ships it as the package data `nsm_core/_assets`, and
`nsm_core.assets` finds it in either place.
"""

from setuptools import find_packages, setup

ASSET_PACKAGES = ["nsm_core._assets"] + [f"nsm_core._assets.{d}"
                                         for d in ("body", "model", "examples")]

setup(
    packages=[*find_packages(include=["nsm_core*", "app*"]), *ASSET_PACKAGES],
    package_dir={"nsm_core._assets": "assets"},
    package_data={p: ["*"] for p in ASSET_PACKAGES},
)
