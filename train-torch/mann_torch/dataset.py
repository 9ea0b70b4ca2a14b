"""A `mann dataset` folder (docs/formats.md), memory-mapped as it is.

The checks are `mann_train::Dataset::load`'s: the manifest's fields, file
names that stay inside the folder, row files of exactly `rows × dims × 4`
bytes (checked before anything is read), clips that tile the rows, every
value finite and of magnitude ≤ 10⁶, the phase in [0, 1) and its increment
in [0, 0.5). Errors name the file. The split into training and validation
rows, and the normalisation statistics, are ported from `mann-train`.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .rng import Rng

MAX_MANIFEST_BYTES = 64 << 20
MAX_ROW_FILE_BYTES = 4 << 30
MAX_ABS_ROW_VALUE = 1e6
DTYPE = "f32-le"
# Rows checked at a time (bounded memory whatever the dataset's size).
_CHUNK_ROWS = 16384


class DatasetError(ValueError):
    """A dataset folder that cannot be trained on; the message names the file."""

    def __init__(self, path: Path | str, message: str) -> None:
        super().__init__(f"{path}: {message}")
        self.path = Path(path)


@dataclass(frozen=True)
class Clip:
    name: str  # `<source>#mirror` for a mirrored copy
    start: int
    end: int


@dataclass
class Split:
    train: np.ndarray  # row indices, int64, in row order
    validation: np.ndarray
    validation_clips: list[str]


@dataclass
class Dataset:
    folder: Path
    schema: str
    fps: float
    inputs: int
    outputs: int
    rows: int
    x: np.ndarray  # memmap, rows × inputs, float32
    y: np.ndarray  # memmap, rows × outputs, float32
    phase: np.ndarray | None  # memmap, rows × 2 (phase, increment), or None
    clips: list[Clip]
    manifest_bytes: bytes
    # The skeleton's joints in feature order, as `mann dataset` writes them
    # (empty in datasets older than that field).
    joint_names: list[str] = field(default_factory=list)

    def split(self, fraction: float, seed: int) -> Split:
        """`Dataset::split`: whole clips (a clip and its mirror together)
        held out, chosen by `seed`, until at least `fraction` of the rows validate."""
        n = self.rows
        if fraction <= 0.0:
            return Split(np.arange(n, dtype=np.int64), np.zeros(0, dtype=np.int64), [])
        keys = sorted({clip_key(c.name) for c in self.clips})
        if len(keys) < 2:
            raise DatasetError(
                self.folder / "manifest.json",
                f"validation holds out whole clips, but the dataset has {len(keys)} clip(s); "
                "give more clips or --validation 0",
            )
        Rng.new(seed).shuffle(keys)
        held: list[str] = []
        held_rows = 0
        for k in keys[:-1]:
            if held_rows >= fraction * n:
                break
            held_rows += sum(c.end - c.start for c in self.clips if clip_key(c.name) == k)
            held.append(k)
        train: list[np.ndarray] = []
        validation: list[np.ndarray] = []
        for c in self.clips:
            side = validation if clip_key(c.name) in held else train
            side.append(np.arange(c.start, c.end, dtype=np.int64))
        cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)  # noqa: E731
        return Split(cat(train), cat(validation), sorted(held))

    def targets(self, kind: str, rows: np.ndarray) -> np.ndarray:
        """Training targets of `rows`: the output rows, and for a PFNN each row's phase increment after them."""
        y = np.asarray(self.y[rows], dtype=np.float32)
        if kind == "pfnn":
            assert self.phase is not None
            y = np.concatenate([y, np.asarray(self.phase[rows, 1:2], dtype=np.float32)], axis=1)
        return y

    def fingerprint(self) -> str:
        """What ranks compare before training: the manifest, the row files'
        sizes, and their first and last MiB."""
        h = hashlib.sha256(self.manifest_bytes)
        for arr in (self.x, self.y, self.phase):
            if arr is None:
                h.update(b"none")
                continue
            flat = arr.reshape(-1).view(np.uint8) if arr.size else np.zeros(0, np.uint8)
            h.update(str(flat.size).encode())
            h.update(flat[: 1 << 20].tobytes())
            h.update(flat[-(1 << 20) :].tobytes())
        return h.hexdigest()


def clip_key(name: str) -> str:
    """A mirrored copy (`<clip>#mirror` or `<clip>.mirror`) shares its original's key."""
    for suffix in ("#mirror", ".mirror"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def statistics(values: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`dataset::statistics`: per-dimension mean and standard deviation over
    `rows` (float64 sums); a standard deviation below 1e-4 is taken as 1."""
    dims = values.shape[1]
    s = np.zeros(dims, dtype=np.float64)
    sq = np.zeros(dims, dtype=np.float64)
    for at in range(0, len(rows), _CHUNK_ROWS):
        v = np.asarray(values[rows[at : at + _CHUNK_ROWS]], dtype=np.float64)
        s += v.sum(axis=0)
        sq += (v * v).sum(axis=0)
    n = float(max(len(rows), 1))
    mean = (s / n).astype(np.float32)
    m = mean.astype(np.float64)
    var = np.maximum(sq / n - m * m, 0.0)
    sd = np.sqrt(var)
    std = np.where(sd < 1e-4, 1.0, sd).astype(np.float32)
    return mean, std


def _field(manifest: dict, name: str, kind: type | tuple[type, ...], mpath: Path):
    if name not in manifest:
        raise DatasetError(mpath, f"not a dataset manifest: missing field `{name}`")
    v = manifest[name]
    if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
        raise DatasetError(mpath, f"not a dataset manifest: `{name}` is {v!r}")
    if isinstance(v, int) and not isinstance(v, bool) and v < 0:
        raise DatasetError(mpath, f"not a dataset manifest: `{name}` is negative ({v})")
    return v


def _confined(folder: Path, field: str, name: str, mpath: Path) -> Path:
    rel = Path(name)
    if not name or rel.is_absolute() or any(p == ".." for p in rel.parts):
        raise DatasetError(mpath, f"`{field}` is {name!r}; expected a file name inside the dataset folder")
    path = folder / rel
    try:
        real = path.resolve(strict=True)
    except (FileNotFoundError, OSError) as e:
        raise DatasetError(path, f"missing (`{field}` in manifest.json): {e.strerror or e}") from None
    if not real.is_relative_to(folder.resolve()):
        raise DatasetError(mpath, f"`{field}` ({name}) leads outside the dataset folder, to {real}")
    return path


def _map_rows(path: Path, rows: int, dims: int, mpath: Path) -> np.ndarray:
    want = rows * dims * 4
    if want > MAX_ROW_FILE_BYTES:
        raise DatasetError(
            mpath,
            f"{rows} rows of {dims} float32 values are more than the {MAX_ROW_FILE_BYTES} bytes a row file may have",
        )
    st = path.stat()
    if not path.is_file():
        raise DatasetError(path, "not a regular file")
    if st.st_size != want:
        raise DatasetError(
            path,
            f"{st.st_size} bytes, but the manifest promises {rows} rows of {dims} float32 values ({want} bytes)",
        )
    if want == 0:
        return np.zeros((rows, dims), dtype="<f4")
    return np.memmap(path, dtype="<f4", mode="r", shape=(rows, dims))


def _check_values(arr: np.ndarray, path: Path, what: str) -> None:
    for at in range(0, arr.shape[0], _CHUNK_ROWS):
        block = np.asarray(arr[at : at + _CHUNK_ROWS])
        bad = ~(np.isfinite(block) & (np.abs(block) <= MAX_ABS_ROW_VALUE))
        if bad.any():
            r, c = np.argwhere(bad)[0]
            v = block[r, c]
            raise DatasetError(
                path, f"{what} row {at + r}, column {c} is {v:e}: not a finite number of magnitude ≤ 1e6"
            )


def _check_phase(arr: np.ndarray, path: Path) -> None:
    for at in range(0, arr.shape[0], _CHUNK_ROWS):
        block = np.asarray(arr[at : at + _CHUNK_ROWS])
        p, d = block[:, 0], block[:, 1]
        bad_p = ~(np.isfinite(p) & (p >= 0.0) & (p < 1.0))
        bad_d = ~(np.isfinite(d) & (d >= 0.0) & (d < 0.5))
        first_p = int(np.argmax(bad_p)) if bad_p.any() else None
        first_d = int(np.argmax(bad_d)) if bad_d.any() else None
        if first_p is not None and (first_d is None or first_p <= first_d):
            raise DatasetError(path, f"row {at + first_p}: phase {p[first_p]} is outside [0, 1)")
        if first_d is not None:
            raise DatasetError(
                path, f"row {at + first_d}: phase increment {d[first_d]} is not in [0, 0.5) cycles per frame"
            )


def load(folder: str | os.PathLike[str], check_values: bool = True) -> Dataset:
    """Opens a `mann dataset` folder; raises `DatasetError` naming the file at fault."""
    folder = Path(folder)
    mpath = folder / "manifest.json"
    if not folder.is_dir():
        raise DatasetError(folder, "not a dataset folder (no such folder); `mann dataset CLIPS… -o DIR` makes one")
    try:
        with open(mpath, "rb") as f:
            text = f.read(MAX_MANIFEST_BYTES + 1)
    except FileNotFoundError:
        raise DatasetError(mpath, "missing: not a `mann dataset` folder") from None
    except OSError as e:
        raise DatasetError(mpath, f"cannot read: {e.strerror or e}") from None
    if len(text) > MAX_MANIFEST_BYTES:
        raise DatasetError(mpath, f"larger than {MAX_MANIFEST_BYTES} bytes")
    try:
        manifest = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DatasetError(mpath, f"not a dataset manifest: {e}") from None
    if not isinstance(manifest, dict):
        raise DatasetError(mpath, "not a dataset manifest: not a JSON object")
    schema = _field(manifest, "schema", str, mpath)
    fps = float(_field(manifest, "fps", (int, float), mpath))
    inputs = _field(manifest, "input_dim", int, mpath)
    outputs = _field(manifest, "output_dim", int, mpath)
    rows = _field(manifest, "rows", int, mpath)
    input_file = _field(manifest, "input_file", str, mpath)
    output_file = _field(manifest, "output_file", str, mpath)
    dtype = _field(manifest, "dtype", str, mpath)
    raw_clips = _field(manifest, "clips", list, mpath)
    phase_file = manifest.get("phase_file")
    joint_names = manifest.get("joint_names", [])
    if not (isinstance(joint_names, list) and all(isinstance(n, str) for n in joint_names)):
        raise DatasetError(mpath, f"not a dataset manifest: `joint_names` is {joint_names!r}")
    if not (np.isfinite(fps) and 0.0 < fps <= 10_000.0):
        raise DatasetError(mpath, f"`fps` is {fps}; expected frames per second in (0, 10000]")
    if dtype != DTYPE:
        raise DatasetError(mpath, f"`dtype` is {dtype!r}; only {DTYPE!r} rows are read")
    if not schema:
        raise DatasetError(mpath, "`schema` is empty")
    if inputs == 0 or outputs == 0:
        raise DatasetError(mpath, "`input_dim` and `output_dim` must be at least 1")
    clips: list[Clip] = []
    for c in raw_clips:
        if not isinstance(c, dict):
            raise DatasetError(mpath, f"not a dataset manifest: clip {c!r} is not an object")
        source = _field(c, "source", str, mpath)
        start = _field(c, "row_start", int, mpath)
        end = _field(c, "row_end", int, mpath)
        if start > end or end > rows:
            raise DatasetError(mpath, f"clip `{source}` covers rows {start}..{end}, outside the {rows} rows")
        clips.append(Clip(f"{source}#mirror" if c.get("mirrored") else source, start, end))
    expect = 0
    for c in clips:
        if c.start != expect:
            raise DatasetError(
                mpath, f"clip `{c.name}` covers rows {c.start}..{c.end}; expected it to start at {expect}"
            )
        expect = c.end
    if expect != rows:
        raise DatasetError(mpath, f"the clips cover {expect} rows but the dataset has {rows}")

    x = _map_rows(_confined(folder, "input_file", input_file, mpath), rows, inputs, mpath)
    y = _map_rows(_confined(folder, "output_file", output_file, mpath), rows, outputs, mpath)
    phase = None
    if phase_file is not None:
        if not isinstance(phase_file, str):
            raise DatasetError(mpath, f"not a dataset manifest: `phase_file` is {phase_file!r}")
        ppath = _confined(folder, "phase_file", phase_file, mpath)
        phase = _map_rows(ppath, rows, 2, mpath)
        if check_values:
            _check_phase(phase, ppath)
    if check_values:
        _check_values(x, folder / input_file, "input")
        _check_values(y, folder / output_file, "output")
    return Dataset(folder, schema, fps, inputs, outputs, rows, x, y, phase, clips, text, joint_names)


def check_schema(data: Dataset) -> None:
    """`mann train` trains the controller's schema (mann-2018, 480 → 363); anything else is refused."""
    from .config import INPUT_DIM, OUTPUT_DIM, SCHEMA

    if data.schema != SCHEMA or (data.inputs, data.outputs) != (INPUT_DIM, OUTPUT_DIM):
        raise DatasetError(
            data.folder / "manifest.json",
            f"schema {data.schema!r} with {data.inputs} → {data.outputs} values a row; "
            f"this trainer trains {SCHEMA!r} ({INPUT_DIM} → {OUTPUT_DIM})",
        )
