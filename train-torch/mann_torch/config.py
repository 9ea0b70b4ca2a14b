"""Sizes and training settings, as `mann-core`'s `MannConfig` and
`mann-train`'s `TrainConfig` (the same fields, serialised the same way)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

# The paper's 19 gating inputs: the paws' velocities, the current sample's
# speed and its six action weights (`mann_core::PAPER_GATING_INDICES`).
PAPER_GATING_INDICES: tuple[int, ...] = (
    285,
    286,
    287,
    345,
    346,
    347,
    393,
    394,
    395,
    441,
    442,
    443,
    84,
    85,
    86,
    87,
    88,
    89,
    90,
)
PAPER_GATING_HIDDEN = 32
PFNN_CONTROL_POINTS = 4

# The feature schema `mann train` trains (`motion::features`).
SCHEMA = "mann-2018"
INPUT_DIM = 480
OUTPUT_DIM = 363

# Output layout of the schema: 6 future trajectory samples × 6 values, then
# 27 joints × (position, forward, up, velocity) × xyz, then the root update.
_TRAJECTORY_OUTPUTS = 6 * 6
_PAW_JOINTS = (10, 15, 19, 23)  # LeftHandSite, RightHandSite, LeftFootSite, RightFootSite


class ConfigError(ValueError):
    """Settings out of range; the message says which."""


def paw_weights(paw: float) -> list[float]:
    """`mann train --paw-weight`: `paw` on the paws' position and velocity
    outputs (24 of the 363), 1 elsewhere; empty for 1 (the plain loss)."""
    if paw == 1.0:
        return []
    w = [1.0] * OUTPUT_DIM
    for j in _PAW_JOINTS:
        base = _TRAJECTORY_OUTPUTS + 12 * j
        for k in [*range(0, 3), *range(9, 12)]:
            w[base + k] = paw
    return w


@dataclass
class ModelConfig:
    """`mann_core::MannConfig`."""

    inputs: int
    outputs: int
    hidden: int
    experts: int
    gating_hidden: int
    gating_indices: list[int]
    kind: str = "mann"

    @classmethod
    def pfnn(cls, inputs: int, outputs: int, hidden: int) -> ModelConfig:
        return cls(inputs, outputs, hidden, PFNN_CONTROL_POINTS, 0, [], "pfnn")

    @property
    def row_inputs(self) -> int:
        return self.inputs + (1 if self.kind == "pfnn" else 0)

    def validate(self) -> None:
        if self.kind not in ("mann", "pfnn"):
            raise ConfigError(f"unknown model kind `{self.kind}` (expected mann or pfnn)")
        for name in ("inputs", "outputs", "hidden"):
            if getattr(self, name) < 1:
                raise ConfigError(f"`{name}` must be at least 1")
        if self.kind == "pfnn":
            if self.experts != PFNN_CONTROL_POINTS:
                raise ConfigError(f"a PFNN has {PFNN_CONTROL_POINTS} control points, not {self.experts} experts")
            if self.gating_hidden != 0 or self.gating_indices:
                raise ConfigError("a PFNN has no gating network (gating_hidden 0, no gating indices)")
            return
        if self.experts < 1 or self.gating_hidden < 1 or not self.gating_indices:
            raise ConfigError("experts, gating hidden and gating indices must be at least 1")
        bad = [i for i in self.gating_indices if not 0 <= i < self.inputs]
        if bad:
            raise ConfigError(f"gating index {bad[0]} is outside the {self.inputs} inputs")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, v: dict[str, Any]) -> ModelConfig:
        return cls(
            inputs=int(v["inputs"]),
            outputs=int(v["outputs"]),
            hidden=int(v["hidden"]),
            experts=int(v["experts"]),
            gating_hidden=int(v["gating_hidden"]),
            gating_indices=[int(i) for i in v["gating_indices"]],
            kind=str(v.get("kind", "mann")),
        )

    def trainable_shapes(self) -> list[tuple[str, tuple[int, ...]]]:
        """Name and shape of every trained tensor, in `TRAINABLE_NAMES` order
        (a PFNN's gating tensors are empty)."""
        i, h, o, k = self.inputs, self.hidden, self.outputs, self.experts
        g, gh = len(self.gating_indices), self.gating_hidden
        gk = k if self.kind == "mann" else 0
        return [
            ("gating.0.weight", (gh, g)),
            ("gating.0.bias", (gh,)),
            ("gating.1.weight", (gh, gh)),
            ("gating.1.bias", (gh,)),
            ("gating.2.weight", (gk, gh)),
            ("gating.2.bias", (gk,)),
            ("experts.0.weight", (k, h, i)),
            ("experts.0.bias", (k, h)),
            ("experts.1.weight", (k, h, h)),
            ("experts.1.bias", (k, h)),
            ("experts.2.weight", (k, o, h)),
            ("experts.2.bias", (k, o)),
        ]


TRAINABLE_NAMES: tuple[str, ...] = tuple(n for n, _ in ModelConfig(1, 1, 1, 1, 1, [0]).trainable_shapes())


@dataclass
class AdamWrConfig:
    """`mann_train::AdamWrConfig` (the paper's settings by default)."""

    learning_rate: float = 1e-4
    weight_decay: float = 2.5e-3
    first_cycle_epochs: float = 10.0
    cycle_mult: float = 2.0
    beta1: float = 0.9
    beta2: float = 0.999
    epsilon: float = 1e-8

    def schedule(self, epoch: float) -> tuple[float, float]:
        """(η, T_i) at a fractional epoch: cosine within warm-restart cycles."""
        # The settings are float32 in the Rust trainer; the schedule is float64.
        f32 = lambda v: float(np.float32(v))  # noqa: E731
        start, length = 0.0, f32(max(f32(self.first_cycle_epochs), f32(1e-3)))
        mult = f32(max(f32(self.cycle_mult), 1.0))
        while epoch >= start + length:
            start += length
            length *= mult
        eta = 0.5 * (1.0 + math.cos(math.pi * (epoch - start) / length))
        return eta, length


@dataclass
class TrainConfig:
    """`mann_train::TrainConfig`; serialised as the Rust trainer does, so a
    checkpoint's `settings` read the same in both."""

    model: str = "mann"
    experts: int = 8
    hidden: int = 512
    gating_hidden: int = PAPER_GATING_HIDDEN
    gating_indices: list[int] = field(default_factory=lambda: list(PAPER_GATING_INDICES))
    epochs: int = 150
    batch_size: int = 32
    keep_prob: float = 0.7
    optimizer: AdamWrConfig = field(default_factory=AdamWrConfig)
    validation_fraction: float = 0.1
    seed: int = 1234
    output_weights: list[float] = field(default_factory=list)
    input_noise: float = 0.0

    def validate(self) -> None:
        gating_ok = self.gating_hidden > 0 or self.model == "pfnn"
        if self.batch_size < 1 or self.experts < 1 or self.hidden < 1 or not gating_ok:
            raise ConfigError("batch size, experts, hidden and gating hidden must be at least 1")
        if self.model not in ("mann", "pfnn"):
            raise ConfigError(f"unknown model kind `{self.model}` (expected mann or pfnn)")
        if self.model == "pfnn" and self.experts != PFNN_CONTROL_POINTS:
            raise ConfigError(f"a PFNN has {PFNN_CONTROL_POINTS} control points, not {self.experts} experts")
        if not 0.0 < self.keep_prob <= 1.0:
            raise ConfigError(f"keep probability {self.keep_prob} is not in (0, 1]")
        w = self.output_weights
        if not all(math.isfinite(v) and 0.0 <= v <= 1e6 for v in w) or (w and all(v == 0.0 for v in w)):
            raise ConfigError("output weights must be finite, in [0, 10⁶], and not all zero")
        if not (math.isfinite(self.input_noise) and 0.0 <= self.input_noise <= 10.0):
            raise ConfigError(f"input noise {self.input_noise} is not in [0, 10]")
        if not 0.0 <= self.validation_fraction < 1.0:
            raise ConfigError(f"validation share {self.validation_fraction} is not in [0, 1)")
        o = self.optimizer
        checks = [
            ("learning rate", 0.0 < o.learning_rate <= 1.0),
            ("weight decay", 0.0 <= o.weight_decay <= 1.0),
            ("first cycle", 0.01 <= o.first_cycle_epochs <= 1e6),
            ("cycle growth", 1.0 <= o.cycle_mult <= 100.0),
            ("beta1", 0.0 <= o.beta1 < 1.0),
            ("beta2", 0.0 <= o.beta2 < 1.0),
            ("epsilon", 0.0 < o.epsilon <= 1.0),
        ]
        for name, ok in checks:
            if not ok:
                raise ConfigError(f"the optimiser's {name} is out of range ({o})")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, v: dict[str, Any]) -> TrainConfig:
        o = v["optimizer"]
        return cls(
            model=str(v.get("model", "mann")),
            experts=int(v["experts"]),
            hidden=int(v["hidden"]),
            gating_hidden=int(v["gating_hidden"]),
            gating_indices=[int(i) for i in v["gating_indices"]],
            epochs=int(v["epochs"]),
            batch_size=int(v["batch_size"]),
            keep_prob=float(v["keep_prob"]),
            optimizer=AdamWrConfig(**{k: float(o[k]) for k in AdamWrConfig.__dataclass_fields__}),
            validation_fraction=float(v["validation_fraction"]),
            seed=int(v["seed"]),
            output_weights=[float(w) for w in v.get("output_weights", [])],
            input_noise=float(v.get("input_noise", 0.0)),
        )
