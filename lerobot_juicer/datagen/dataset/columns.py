"""A LeRobotDataset's non-video columns as numpy arrays, at the precision the dataset stores them.

Hugging Face datasets' numpy formatter returns every float column as float32, which rounds `sim_state`
(stored float64) by up to 1e-7: an env set to such a state is not the recorded one, and the difference
grows through contacts. Reading the Arrow table keeps each column's stored dtype.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa


def read_columns(dataset, names: list[str]) -> dict[str, np.ndarray]:
    """`names` of every frame, in the dataset's row order (fixed-size features as (frames, *shape))."""
    table = dataset.hf_dataset.select_columns(names).with_format("arrow")[:]
    return {name: _to_numpy(table.column(name).combine_chunks()) for name in names}


def _to_numpy(array: pa.Array) -> np.ndarray:
    if pa.types.is_fixed_size_list(array.type):
        values = _to_numpy(array.flatten())
        return values.reshape(len(array), array.type.list_size, *values.shape[1:])
    if pa.types.is_list(array.type) or pa.types.is_large_list(array.type):
        return np.asarray(array.to_pylist())
    return array.to_numpy(zero_copy_only=False)
