"""The dataset: builder (resumable shards) and reader (records, split, garments)."""

from .dataset import Garment, GarmentDataset
from .shards import DatasetError, GarmentRecord

__all__ = ["Garment", "GarmentDataset", "DatasetError", "GarmentRecord"]
