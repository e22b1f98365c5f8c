"""The results table of an evaluation: one row per trial, streamed to a CSV (or Parquet) file.

CSV layout: a first line ``# kiel_drake evaluation {json}`` (behaviour, scenario fingerprint,
options), then the header, then one line per finished trial, appended and flushed as the
trial ends, so an interrupted run (Ctrl-C, a killed process) leaves a readable file with the
finished trials. When a later row brings a new column the file is rewritten atomically with
the wider header. A ``.parquet`` path is rewritten atomically (``pyarrow``) after each row.

``--resume`` reads the file back, refuses one of another behaviour, scenario or options
(nothing is overwritten) and skips the seeds already in it.
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from kiel_drake.io import write_bytes, write_text

__all__ = ["ResultsError", "ResultsFile", "read_results"]

_MAGIC = "# kiel_drake evaluation "


class ResultsError(ValueError):
    """A results file that cannot be used (another evaluation's, or damaged)."""


def _parse(value: str) -> Any:
    if value == "":
        return ""
    if value in ("True", "False"):
        return value == "True"
    try:
        return int(value)
    except ValueError:
        pass
    try:
        return float(value)
    except ValueError:
        return value


def _read_csv(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    text = path.read_text(encoding="utf-8")
    if not text.startswith(_MAGIC):
        raise ResultsError(f"{path}: not a kiel_drake results file")
    first, _, rest = text.partition("\n")
    try:
        meta = json.loads(first[len(_MAGIC):])
    except json.JSONDecodeError:
        raise ResultsError(f"{path}: damaged header line") from None
    if rest and not rest.endswith("\n"):  # a line cut off by a crash: drop it
        rest = rest[: rest.rfind("\n") + 1]
    rows = [{k: _parse(v) for k, v in r.items()} for r in csv.DictReader(io.StringIO(rest))]
    return meta, rows


def _read_parquet(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as err:
        raise ResultsError(f"{path}: not a readable Parquet file ({err})") from None
    raw = (table.schema.metadata or {}).get(b"kiel_drake")
    if raw is None:
        raise ResultsError(f"{path}: not a kiel_drake results file")
    return json.loads(raw.decode()), table.to_pylist()


def read_results(path: str | os.PathLike) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(metadata, rows) of a results file written by :class:`ResultsFile`."""
    path = Path(path)
    if not path.is_file():
        raise ResultsError(f"{path}: no such results file")
    if path.suffix == ".parquet":
        return _read_parquet(path)
    return _read_csv(path)


class ResultsFile:
    """Rows of one evaluation, streamed to ``path`` (``.csv`` or ``.parquet``).

    An existing file is continued with ``resume`` (after checking it is the same
    evaluation), replaced with ``overwrite`` (the default results file of an output folder),
    and otherwise refused.
    """

    def __init__(self, path: str | os.PathLike, meta: Mapping[str, Any], *,
                 resume: bool = False, overwrite: bool = False) -> None:
        self.path = Path(path)
        self.meta = dict(meta)
        self.rows: list[dict[str, Any]] = []
        self.columns: list[str] = []
        if self.path.suffix not in (".csv", ".parquet"):
            raise ResultsError(f"--results {self.path}: use a .csv or .parquet file")
        if self.path.exists() and not (overwrite and not resume):
            if not resume:
                raise ResultsError(f"--results {self.path} exists: add --resume to continue it "
                                   "or give another file")
            old_meta, rows = read_results(self.path)
            for key in ("behaviour", "scenario", "options"):
                if old_meta.get(key) != self.meta.get(key):
                    raise ResultsError(
                        f"--resume {self.path}: the file holds another evaluation (its {key} "
                        f"differs: {str(old_meta.get(key))[:40]} vs {str(self.meta.get(key))[:40]})"
                        "; nothing was changed")
            self.rows = rows
            for row in rows:
                self.columns += [k for k in row if k not in self.columns]
        elif not self.path.parent.is_dir():
            raise ResultsError(f"--results {self.path}: the folder {self.path.parent} does not "
                               "exist")
        else:
            self._rewrite()

    @property
    def done_seeds(self) -> set[int]:
        """Seeds already in the file."""
        return {int(r["seed"]) for r in self.rows if "seed" in r}

    def _csv_text(self, rows: Sequence[Mapping[str, Any]], header: bool) -> str:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=self.columns, extrasaction="ignore",
                                lineterminator="\n")
        if header:
            writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "") for k in self.columns})
        return buffer.getvalue()

    def _rewrite(self) -> None:
        if self.path.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            columns = {c: [r.get(c) for r in self.rows] for c in self.columns}
            table = pa.table(columns) if self.columns else pa.table({})
            table = table.replace_schema_metadata({"kiel_drake": json.dumps(self.meta)})
            buffer = pa.BufferOutputStream()
            pq.write_table(table, buffer)
            write_bytes(self.path, buffer.getvalue().to_pybytes())
            return
        text = _MAGIC + json.dumps(self.meta, sort_keys=True) + "\n"
        if self.columns:
            text += self._csv_text(self.rows, header=True)
        write_text(self.path, text)

    def append(self, row: Mapping[str, Any]) -> None:
        """Add one trial's row and make it durable before returning."""
        row = dict(row)
        self.rows.append(row)
        new = [k for k in row if k not in self.columns]
        if new or self.path.suffix == ".parquet" or len(self.rows) == 1:
            self.columns += new
            self._rewrite()
            return
        with open(self.path, "a", encoding="utf-8") as handle:
            handle.write(self._csv_text([row], header=False))
            handle.flush()
            os.fsync(handle.fileno())
