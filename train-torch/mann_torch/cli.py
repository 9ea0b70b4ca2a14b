"""`mann-torch-train`: `mann train` on PyTorch (the same flags), in one
process or under `torchrun --nproc_per_node N -m mann_torch …`.

After every epoch rank 0 writes the model, `MODEL.checkpoint.safetensors`
(the same format as `mann train`'s: either trainer resumes the other's) and
`MODEL.loss.csv`, atomically. Ctrl-C (or SIGTERM) stops every rank after
the same batch and writes them too; `--resume` continues there.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from . import checkpoint as ckpt
from . import dataset as ds
from . import dist
from .config import PFNN_CONTROL_POINTS, SCHEMA, AdamWrConfig, ConfigError, TrainConfig, paw_weights
from .model_io import ModelFileError, save_model, write_atomically
from .optim import CompileError
from .train import Progress, Trainer, TrainError

PROG = "mann-torch-train"


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Trains a MANN (or, with --model pfnn, a PFNN) on a `mann dataset` folder with PyTorch; "
        "the same networks, initialisation, split, loss and AdamWR as `mann train`. Several processes: "
        "torchrun --nproc_per_node N -m mann_torch DATASET … (DDP: NCCL on GPUs, Gloo on CPUs).",
    )
    a = p.add_argument
    a("dataset", type=Path, help="Dataset folder written by `mann dataset`.")
    a(
        "--model",
        choices=["mann", "pfnn"],
        default="mann",
        help="`mann` (experts blended by a gating network) or `pfnn` (4 control points blended by the phase; "
        "needs a dataset with phase.f32) [default: mann]",
    )
    a("--experts", type=int, help="Number of experts K [default: 8; a PFNN has 4 control points]")
    a("--hidden", type=int, help="Hidden width H of the motion prediction network [default: 512]")
    a("--epochs", type=int, default=150, help="Epochs in all (with --resume: the total to reach) [default: 150]")
    a("-o", "--output", type=Path, required=True, help="Output model file (.safetensors).")
    a("--threads", type=int, help="CPU threads per process (default: the cores shared among this machine's ranks)")
    a("--resume", action="store_true", help="Continue from MODEL.checkpoint.safetensors.")
    a(
        "--bench",
        action="store_true",
        help="Train a fixed number of batches and print the throughput as JSON; writes nothing.",
    )
    a(
        "--bench-batches",
        type=int,
        default=100,
        help="Batches timed by --bench (after 5 warm-up batches) [default: 100]",
    )
    a("--batch-size", type=int, default=32, help="Global batch size (summed over all ranks) [default: 32]")
    a("--learning-rate", type=float, default=1e-4, help="[default: 1e-4]")
    a(
        "--weight-decay",
        type=float,
        default=2.5e-3,
        help="Normalised weight decay (scaled by √(1/(batches per epoch · cycle length))) [default: 2.5e-3]",
    )
    a("--keep-prob", type=float, default=0.7, help="Dropout keep probability [default: 0.7]")
    a("--first-cycle", type=float, default=10.0, help="Length in epochs of the first warm-restart cycle [default: 10]")
    a("--cycle-mult", type=float, default=2.0, help="Growth of each following cycle [default: 2]")
    a(
        "--validation",
        type=float,
        default=0.1,
        help="Share of rows held out as whole clips for validation [default: 0.1]",
    )
    a("--seed", type=int, default=1234, help="[default: 1234]")
    a(
        "--paw-weight",
        type=float,
        default=1.0,
        help="Loss weight of the four paws' position and velocity outputs (24 of the 363; the others weigh 1). "
        "The validation loss stays unweighted. [default: 1]",
    )
    a(
        "--input-noise",
        type=float,
        default=0.0,
        help="Standard deviation of Gaussian noise added to the normalised inputs of training rows [default: 0]",
    )
    a("--device", default="auto", help="auto (CUDA, then MPS, then CPU), cpu, cuda or mps [default: auto]")
    a(
        "--record-rows",
        type=Path,
        metavar="DIR",
        help="Write the training rows each rank trained on, in order, to DIR/rank<R>.rows.npy "
        "(for checking the sharding).",
    )
    a(
        "--compile",
        action="store_true",
        help="Fuse the AdamWR step with torch.compile (one pass over memory instead of eight; compiled at the first "
        "batch, which takes seconds and needs a C++ compiler on the CPU).",
    )
    a("--no-progress", action="store_true", help="No progress bar (the per-epoch lines stay).")
    return p


class Stop:
    """Ctrl-C and SIGTERM ask the loop to stop after the current batch (every
    rank after the same one); a second Ctrl-C ends at once. (`torchrun`
    answers a Ctrl-C with SIGTERM to its workers: that is no second one.)"""

    def __init__(self) -> None:
        self.asked = False
        self.interrupts = 0

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        self.asked = True
        if signum == signal.SIGINT:
            self.interrupts += 1
            if self.interrupts > 1:
                raise KeyboardInterrupt

    def __call__(self) -> bool:
        return self.asked


def companion(model: Path, suffix: str) -> Path:
    """`MODEL.checkpoint.safetensors`, `MODEL.loss.csv` beside `MODEL.safetensors`."""
    return model.with_name(model.stem + suffix)


def file_name(path: Path) -> str:
    name = path.name or path.resolve().name
    return name or str(path)


def portable_command(args: list[str]) -> str:
    """The command with every path (an argument with a `/`) cut to its file name."""
    out = [PROG]
    for arg in args:
        key, eq, value = arg.partition("=")
        if eq and key.startswith("--") and "/" in value:
            out.append(f"{key}={file_name(Path(value))}")
        elif "/" in arg:
            out.append(file_name(Path(arg)))
        else:
            out.append(arg)
    return " ".join(out)


def log(world: dist.World, message: str) -> None:
    if world.main:
        from tqdm import tqdm

        tqdm.write(f"{PROG}: {message}", file=sys.stderr)


def _settings(a: argparse.Namespace) -> TrainConfig:
    if a.model == "pfnn":
        if a.experts is not None and a.experts != PFNN_CONTROL_POINTS:
            raise ConfigError(
                f"--experts {a.experts}: a PFNN has {PFNN_CONTROL_POINTS} control points (leave --experts out)"
            )
        experts = PFNN_CONTROL_POINTS
    else:
        experts = 8 if a.experts is None else a.experts
    return TrainConfig(
        model=a.model,
        experts=experts,
        hidden=512 if a.hidden is None else a.hidden,
        epochs=a.epochs,
        batch_size=a.batch_size,
        keep_prob=a.keep_prob,
        optimizer=AdamWrConfig(
            learning_rate=a.learning_rate,
            weight_decay=a.weight_decay,
            first_cycle_epochs=a.first_cycle,
            cycle_mult=a.cycle_mult,
        ),
        validation_fraction=a.validation,
        seed=a.seed,
        output_weights=paw_weights(a.paw_weight),
        input_noise=a.input_noise,
    )


def _prepare(a: argparse.Namespace, world: dist.World) -> Trainer:
    """Loads and checks everything on every rank; any rank's error stops all ranks before training."""
    error: str | None = None
    data = None
    try:
        data = ds.load(a.dataset)
        ds.check_schema(data)
        if a.model == "pfnn" and data.phase is None:
            raise ds.DatasetError(
                a.dataset,
                "this dataset has no phase (no phase.f32 beside input.f32), and a PFNN trains on it; "
                f"build the dataset again with `mann dataset CLIPS… -o {a.dataset}`, which writes phase.f32, "
                f"or train a MANN (--model mann)",
            )
        config = _settings(a)
        config.validate()
    except (ds.DatasetError, ConfigError, OSError) as e:
        error = str(e)
    dist.agree(world, error)
    assert data is not None
    dist.same_everywhere(world, "the dataset", data.fingerprint()[:16], f" ({a.dataset})")
    dist.same_everywhere(world, "the settings", json.dumps(sorted(vars(a).items()), default=str))

    checkpoint = companion(a.output, ".checkpoint.safetensors")
    if a.resume:
        # Rank 0 reads the checkpoint (the output folder need not be shared) and hands it to the others.
        loaded: ckpt.Checkpoint | str
        if world.main:
            try:
                loaded = ckpt.load(checkpoint, data.inputs, data.outputs)
                _check_resume(a, loaded, checkpoint)
            except (ckpt.CheckpointError, ConfigError) as e:
                loaded = str(e)
        else:
            loaded = ""
        loaded = dist.broadcast(world, loaded)
        if isinstance(loaded, str):
            raise dist.WorldError(f"resuming: {loaded}")
        error = None
        try:
            trainer = Trainer.from_checkpoint(loaded, data, world, a.compile)
        except (TrainError, ds.DatasetError) as e:
            error = f"{checkpoint}: {e}"
        dist.agree(world, error)
        trainer.config.epochs = a.epochs
        return trainer
    joints = list(data.joint_names) if data.schema == SCHEMA else []
    try:
        trainer = Trainer.fresh(data, _settings(a), world, data.schema, joints, a.compile)
    except (TrainError, ds.DatasetError, ConfigError) as e:
        error = str(e)
    dist.agree(world, error)
    return trainer


def _check_resume(a: argparse.Namespace, ck: ckpt.Checkpoint, path: Path) -> None:
    if ck.model.kind != a.model:
        names = {"mann": "MANN model (gating network)", "pfnn": "PFNN model (phase function)"}
        raise ckpt.CheckpointError(path, f"holds a {names[ck.model.kind]}, but a {names[a.model]} is needed here")
    asked = (
        ck.model.experts if a.experts is None else a.experts,
        ck.model.hidden if a.hidden is None else a.hidden,
    )
    if asked != (ck.model.experts, ck.model.hidden):
        raise ckpt.CheckpointError(
            path,
            f"trains {ck.model.experts} experts × {ck.model.hidden} hidden, but the command asks for "
            f"{asked[0]} × {asked[1]}: give the checkpoint's sizes (or leave --experts and --hidden out) to resume, "
            "or train a new model without --resume",
        )


def run(argv: list[str]) -> int:
    a = parser().parse_args(argv)
    world = dist.start(a.device)
    try:
        return _run(a, argv, world)
    finally:
        dist.stop(world)


def _run(a: argparse.Namespace, argv: list[str], world: dist.World) -> int:
    threads = a.threads or max(1, (os.cpu_count() or 1) // max(world.local_size, 1))
    torch.set_num_threads(threads)
    trainer = _prepare(a, world)
    stop = Stop()
    stop.install()

    if a.bench:
        trainer.train(max_batches=5)
        start = time.perf_counter()
        before = trainer.loop.epoch
        trainer.train(max_batches=a.bench_batches)
        seconds = time.perf_counter() - start
        if trainer.loop.epoch != before:
            log(world, "the benchmark crossed an epoch boundary; its time includes a validation pass")
        if world.main:
            print(
                json.dumps(
                    {
                        "samples_per_s": a.bench_batches * trainer.config.batch_size / seconds,
                        "batches": a.bench_batches,
                        "batch_size": trainer.config.batch_size,
                        "model": trainer.model.kind,
                        "experts": trainer.model.experts,
                        "hidden": trainer.model.hidden,
                        "threads": threads,
                        "processes": world.size,
                        "device": str(world.device),
                        "seconds": seconds,
                    }
                )
            )
        return 0

    checkpoint = companion(a.output, ".checkpoint.safetensors")
    if trainer.loop.epoch >= a.epochs:
        raise TrainError(f"{checkpoint} already has {trainer.loop.epoch} epochs; ask for more with --epochs")
    if world.main and a.output.parent != Path(""):
        a.output.parent.mkdir(parents=True, exist_ok=True)
    m = trainer.model
    kind = "MANN model (gating network)" if m.kind == "mann" else "PFNN model (phase function)"
    log(
        world,
        (
            f"training a {kind} of {m.experts} experts × {m.hidden} hidden on {len(trainer.train_rows)} rows "
            f"({len(trainer.validation_rows)} validation rows from "
            f"{len(trainer.loop.validation_clips)} held-out clips), "
            f"{world.size} process(es) on {world.device}{f' ({world.backend})' if world.distributed else ''}, "
            f"{threads} thread(s) each"
        ),
    )
    if trainer.loop.epoch or trainer.loop.batch:
        log(world, f"resuming at epoch {trainer.loop.epoch} (batch {trainer.loop.batch}) of {a.epochs}")
    baseline = trainer.mean_predictor_loss(trainer.validation_rows)
    if baseline is not None:
        log(world, f"validation loss of predicting the mean: {baseline:.4f}")
    command = portable_command(argv)
    dataset_name = file_name(a.dataset)

    def save(t: Trainer) -> None:
        if not world.main:
            return
        last = t.loop.history[-1] if t.loop.history else None
        prov: dict[str, Any] = {
            "dataset": dataset_name,
            "train_rows": len(t.train_rows),
            "validation_rows": len(t.validation_rows),
            "validation_clips": t.loop.validation_clips,
            "epochs": t.loop.epoch,
            "settings": t.config.to_json(),
            "train_loss": last["train_loss"] if last else None,
            "validation_loss": last["validation_loss"] if last else None,
            "validation_loss_of_mean": baseline,
            "wall_time_s": sum(r["seconds"] for r in t.loop.history),
            "command": command,
            "trainer": "mann-torch-train (PyTorch)",
            "processes": world.size,
            "device": world.device.type,
        }
        save_model(a.output, t.net, t.info.get("schema", t.data.schema), t.info.get("joint_names", []), prov)
        ckpt.save(checkpoint, t.to_checkpoint())
        write_atomically(companion(a.output, ".loss.csv"), t.loss_csv().encode())

    from tqdm import tqdm

    total = trainer.batches * (a.epochs - trainer.loop.epoch) - trainer.loop.batch
    bar = tqdm(
        total=total,
        disable=not world.main or a.no_progress,
        file=sys.stderr,
        unit="batch",
        dynamic_ncols=True,
        bar_format="{elapsed} [{bar:30}] {percentage:3.0f}% {desc} (eta {remaining})",
        ascii=" =>",
    )
    last_batch = [trainer.loop.batch]

    def progress(p: Progress) -> None:
        bar.set_description_str(f"epoch {p.epoch + 1}/{a.epochs} loss {p.loss:.4f} · {p.samples_per_s:.0f} samples/s")
        step = p.batch - last_batch[0] if p.batch >= last_batch[0] else p.batch
        bar.update(step)
        last_batch[0] = p.batch if p.batch < p.batches else 0

    def on_epoch(t: Trainer, r: dict[str, Any]) -> None:
        v = "" if r["validation_loss"] is None else f", validation {r['validation_loss']:.4f}"
        log(world, f"epoch {r['epoch']}: train {r['train_loss']:.4f}{v} ({r['samples_per_s']:.0f} samples/s)")
        save(t)

    trainer.record_rows = a.record_rows is not None
    start = time.perf_counter()
    finished = trainer.train(stop=stop, progress=progress, on_epoch=on_epoch)
    bar.close()
    if a.record_rows is not None:
        a.record_rows.mkdir(parents=True, exist_ok=True)
        rows = np.concatenate(trainer.seen_rows) if trainer.seen_rows else np.zeros(0, np.int64)
        np.save(a.record_rows / f"rank{world.rank}.rows.npy", rows)
    if not finished:
        save(trainer)
        log(world, f"interrupted: checkpoint written to {checkpoint} — continue with the same command and --resume")
        return 130
    log(
        world,
        f"trained {a.epochs} epochs in {time.perf_counter() - start:.0f} s → {a.output} "
        f"(loss curve: {companion(a.output, '.loss.csv')})",
    )
    return 0


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    try:
        code = run(argv)
    except (
        ds.DatasetError,
        ckpt.CheckpointError,
        ConfigError,
        TrainError,
        ModelFileError,
        dist.WorldError,
        CompileError,
    ) as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        code = 130
    sys.exit(code)
