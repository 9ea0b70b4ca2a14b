"""Bad input stops before training, with an error naming the file or the rank."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run, trainer_cmd
from fakes import write_dataset

from mann_torch import dataset as ds

SMALL = ["--experts", "2", "--hidden", "16", "--validation", "0.25", "--threads", "1", "--no-progress"]


def _fails(args: list[str | Path]) -> str:
    p = run([*trainer_cmd(), *args], check=False)
    assert p.returncode == 2, f"exit {p.returncode}\n{p.stderr}"
    assert "Traceback" not in p.stderr, p.stderr
    assert "epoch 1" not in p.stderr, "no training before the error"
    return p.stderr


def _edit_manifest(folder: Path, **changes: object) -> None:
    m = json.loads((folder / "manifest.json").read_text())
    m.update(changes)
    (folder / "manifest.json").write_text(json.dumps(m))


def test_another_schema_version_is_refused_naming_the_manifest(fake_dataset: Path, tmp_path: Path) -> None:
    _edit_manifest(fake_dataset, schema="mann-2017")
    err = _fails([fake_dataset, "-o", tmp_path / "m.safetensors", *SMALL])
    assert f"{fake_dataset / 'manifest.json'}: schema 'mann-2017'" in err and "'mann-2018'" in err, err
    assert not (tmp_path / "m.safetensors").exists()


def test_missing_or_short_row_files_are_named(fake_dataset: Path, tmp_path: Path) -> None:
    (fake_dataset / "output.f32").unlink()
    err = _fails([fake_dataset, "-o", tmp_path / "m.safetensors", *SMALL])
    assert f"{fake_dataset / 'output.f32'}: missing" in err, err
    other = write_dataset(tmp_path / "other")
    with open(other / "phase.f32", "r+b") as f:
        f.truncate(100)
    err = _fails([other, "-o", tmp_path / "m.safetensors", *SMALL])
    assert f"{other / 'phase.f32'}: 100 bytes, but the manifest promises 480 rows of 2 float32 values" in err, err
    assert "mann dataset" in _fails([tmp_path / "nowhere", "-o", tmp_path / "m.safetensors"])


def test_broken_manifests_and_values_are_named(tmp_path: Path) -> None:
    cases = {
        "dtype": ({"dtype": "f64-le"}, "`dtype` is 'f64-le'"),
        "escape": ({"input_file": "../x.f32"}, "expected a file name inside the dataset folder"),
        "clips": ({"rows": 481}, "clips cover 480 rows but the dataset has 481"),
    }
    for name, (change, message) in cases.items():
        d = write_dataset(tmp_path / name)
        _edit_manifest(d, **change)
        with pytest.raises(ds.DatasetError, match=message.replace("(", r"\(").replace(")", r"\)")):
            ds.load(d)
    d = write_dataset(tmp_path / "nan")
    with open(d / "input.f32", "r+b") as f:
        f.seek(4 * (480 * 3 + 7))
        f.write(b"\x00\x00\xc0\x7f")  # NaN
    with pytest.raises(ds.DatasetError, match=r"input.f32: input row 3, column 7 is nan"):
        ds.load(d)


def test_a_pfnn_needs_the_phase(tmp_path: Path) -> None:
    d = write_dataset(tmp_path / "ds", phase=False)
    err = _fails([d, "--model", "pfnn", "-o", tmp_path / "m.safetensors", *SMALL])
    assert "has no phase" in err and "phase.f32" in err, err
    with_phase = write_dataset(tmp_path / "with-phase")
    err = _fails([with_phase, "--model", "pfnn", "-o", tmp_path / "m.safetensors", *SMALL[:2]])
    assert "--experts 2: a PFNN has 4 control points" in err, err


def test_resuming_with_another_model_size_is_refused(fake_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.safetensors"
    run([*trainer_cmd(), fake_dataset, "-o", out, "--epochs", "1", *SMALL])
    err = _fails([fake_dataset, "-o", out, "--epochs", "2", "--resume", *SMALL[:2], "--hidden", "32"])
    ck = tmp_path / "m.checkpoint.safetensors"
    assert f"{ck}: trains 2 experts × 16 hidden, but the command asks for 2 × 32" in err, err
    err = _fails([fake_dataset, "-o", out, "--epochs", "2", "--resume", "--model", "pfnn"])
    assert "holds a MANN model (gating network), but a PFNN model (phase function) is needed here" in err, err
    err = _fails([fake_dataset, "-o", tmp_path / "none.safetensors", "--resume"])
    assert "none.checkpoint.safetensors: cannot read the checkpoint" in err, err
    # The sizes left out: the checkpoint's are used.
    run([*trainer_cmd(), fake_dataset, "-o", out, "--epochs", "2", "--resume", "--no-progress"])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _two_ranks(a: Path, b: Path, out: Path) -> tuple[list[subprocess.Popen], list[str]]:
    """Starts rank 0 on dataset `a` and rank 1 on `b` as torchrun would; returns them and their stderr."""
    port = _free_port()
    procs = []
    for rank, data in ((0, a), (1, b)):
        env = {
            **os.environ,
            "RANK": str(rank),
            "LOCAL_RANK": str(rank),
            "WORLD_SIZE": "2",
            "LOCAL_WORLD_SIZE": "2",
            "MASTER_ADDR": "127.0.0.1",
            "MASTER_PORT": str(port),
            "TQDM_DISABLE": "1",
        }
        cmd = [sys.executable, "-m", "mann_torch", str(data), "-o", str(out), *SMALL]
        procs.append(subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True))
    errs = [p.communicate(timeout=120)[1] for p in procs]
    return procs, errs


def test_ranks_that_disagree_on_the_dataset_stop_before_training(tmp_path: Path) -> None:
    """Two ranks (started as torchrun starts them) given different datasets."""
    a = write_dataset(tmp_path / "a", seed=1)
    b = write_dataset(tmp_path / "b", seed=2)
    procs, errs = _two_ranks(a, b, tmp_path / "m.safetensors")
    assert all(p.returncode == 2 for p in procs), errs
    for err in errs:
        assert "rank 1 disagrees with rank 0 on the dataset" in err, err
        assert "epoch 1" not in err
    # A rank whose dataset is broken is named on every rank.
    (b / "input.f32").unlink()
    _, errs = _two_ranks(a, b, tmp_path / "m.safetensors")
    for err in errs:
        assert f"rank 1: {b / 'input.f32'}: missing" in err, err
    assert not (tmp_path / "m.safetensors").exists()


def test_compile_without_a_compiler_is_a_clear_error(fake_dataset: Path, tmp_path: Path) -> None:
    env = {"CXX": str(tmp_path / "no-compiler"), "TORCHINDUCTOR_CACHE_DIR": str(tmp_path / "cache")}
    p = run([*trainer_cmd(), fake_dataset, "-o", tmp_path / "m.safetensors", "--compile", *SMALL], check=False, env=env)
    assert p.returncode == 2 and "--compile: torch.compile could not build the AdamWR step" in p.stderr, p.stderr
    assert "train without --compile" in p.stderr and "Traceback" not in p.stderr
