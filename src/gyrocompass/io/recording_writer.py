"""Writing recordings in the project's format: Parquet, written to a temporary name and renamed.

Columns ``time_s``, ``rate_deg_s``, ``temperature_c`` (the latest temperature reading at each
sample, NaN before the first), ``stage_angle_deg`` (the controller's read-back); the metadata
(sensor spec, seed, latitude, truth, ...) is JSON under the key ``gyrocompass``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from gyrocompass.core.records.samples import FEW_VALUED_COLUMNS, GRID_COLUMNS, RECORDING_COLUMNS
from gyrocompass.core.records.samples import GyroBlock
from gyrocompass.io.recordings import METADATA_KEY

SCHEMA = pa.schema([(name, pa.from_numpy_dtype(np.dtype(dtype))) for name, dtype in RECORDING_COLUMNS])
_DICTIONARY_COLUMNS = [name for name in SCHEMA.names if name in FEW_VALUED_COLUMNS]
_SPLIT_COLUMNS = [name for name in SCHEMA.names if name in GRID_COLUMNS]


class RecordingWriter:
    """Append blocks of samples; ``close`` renames the finished file into place."""

    def __init__(self, path: str | os.PathLike, metadata: dict) -> None:
        self.path = Path(path)
        self.tmp = self.path.with_name(self.path.name + ".partial")
        schema = SCHEMA.with_metadata({METADATA_KEY: json.dumps(metadata).encode()})
        self._writer = pq.ParquetWriter(self.tmp, schema, compression="zstd", use_dictionary=_DICTIONARY_COLUMNS,
                                        use_byte_stream_split=_SPLIT_COLUMNS)
        self._last_temp = float("nan")
        self.n = 0

    def write(self, block: GyroBlock, stage_angle_deg: float) -> None:
        """Append one block of samples read at ``stage_angle_deg``."""
        if block.n == 0:
            return
        temps = block.temperature_at_samples(self._last_temp)
        if block.temp_time_s.size:
            self._last_temp = float(block.temperature_c[-1])
        table = pa.table(
            {
                "time_s": block.time_s,
                "rate_deg_s": block.rate_deg_s,
                "temperature_c": temps,
                "stage_angle_deg": np.full(block.n, float(stage_angle_deg)),
            },
            schema=SCHEMA,
        )
        self._writer.write_table(table, row_group_size=1 << 20)
        self.n += block.n

    def close(self) -> None:
        """Finish the file and rename it into place."""
        self._writer.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        """Close and remove the unfinished file."""
        try:
            self._writer.close()
        finally:
            self.tmp.unlink(missing_ok=True)
