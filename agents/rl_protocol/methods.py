"""The methods of the RL protocol: (algorithm, observation mode, config) and where their runs live."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..config import HYPERPARAMS_DIR

__all__ = ["Method", "METHODS", "DEFAULT_METHODS", "CURVE_CONDITIONS", "parse_methods", "method_dir"]

#: the conditions of the standard suite the learning curves are measured on (each run's ``eval_conditions``)
CURVE_CONDITIONS = ("nominal", "roughness_x4", "sensor_delay_4", "step_1mm")

PROTOCOL_DIR = HYPERPARAMS_DIR / "rl_protocol"


@dataclasses.dataclass(frozen=True)
class Method:
    """One row of the protocol: ``algo`` trained with ``config`` (a train.py --config file)."""

    name: str
    algo: str
    observation: str  # "sensors" or "preview" (state + 0.5 s of guideway ahead)
    config: Path | None  # None: the algorithm's default file (agents/hyperparams/<algo>.yml)
    description: str

    def train_args(self) -> list[str]:
        """``train.py`` arguments every run of the method shares (the sweep adds ``--seed``)."""
        args = ["--algo", self.algo]
        if self.config is not None:
            args += ["--config", str(self.config)]
        return args


METHODS = {m.name: m for m in (
    Method("ppo_sensors", "ppo", "sensors", PROTOCOL_DIR / "ppo_sensors.yml",
           "PPO, the whole controller, from the sensors"),
    Method("ppo_preview", "ppo", "preview", PROTOCOL_DIR / "ppo_preview.yml",
           "PPO, the whole controller, from the state and 0.5 s of preview"),
    Method("sac_sensors", "sac", "sensors", PROTOCOL_DIR / "sac_sensors.yml",
           "SAC, the whole controller, from the sensors"),
    Method("sac_preview", "sac", "preview", PROTOCOL_DIR / "sac_preview.yml",
           "SAC, the whole controller, from the state and 0.5 s of preview"),
    Method("td3_sensors", "td3", "sensors", PROTOCOL_DIR / "td3_sensors.yml",
           "TD3, the whole controller, from the sensors"),
    Method("td3_preview", "td3", "preview", PROTOCOL_DIR / "td3_preview.yml",
           "TD3, the whole controller, from the state and 0.5 s of preview"),
    Method("ppo_residual", "ppo", "sensors", PROTOCOL_DIR / "ppo_residual.yml",
           "the shipped default: PPO residual on LQG (agents/hyperparams/ppo.yml), with learning curves"),
)}

DEFAULT_METHODS = tuple(METHODS)


def parse_methods(text: str) -> list[str]:
    """Comma-separated method names (of :data:`METHODS`), in order, without repeats; ValueError naming the bad."""
    names = list(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    bad = [n for n in names if n not in METHODS]
    if bad or not names:
        raise ValueError(f"unknown method(s) {', '.join(bad) or repr(text)}; choose from {', '.join(METHODS)}")
    return names


def method_dir(out: Path, name: str) -> Path:
    """The published runs of a method under the protocol's results directory ``out``."""
    return Path(out) / "runs" / name
