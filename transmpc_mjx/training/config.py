"""Training configuration: one frozen dataclass, named presets, JSON round trip."""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field


OBJECTIVES = ("mean_cost", "mean_log_cost")


@dataclass(frozen=True)
class TrainConfig:
    """Every value that affects a training result (recorded beside each checkpoint).

    Attributes:
      plant / dynamics / policy: registry names ("vehicle", "analytic"|"mjx", "transmpc").
      preset: the preset these values came from (informational).
      n_max: maximum horizon N_max.
      model: architecture sizes passed to the policy builder, and ``mirror`` (true: the policy
        is canonicalised under the plant's reflection symmetry, ``policies.make_policy``).
      n_envs: parallel environments in the sampling phase.
      episode_len: M, steps between resets of each environment.
      buffer_size: replay buffer capacity (states with their reference windows).
      batch_size: states per learning step (each with its own N ~ U[1, N_max]).
      steps: learning iterations; each iteration is one sampling step of every environment
        followed by one gradient step.
      learning_rate / final_learning_rate: Adam step size, cosine-decayed to the final value.
      ema_decay: the policy that is logged, validated and saved is an exponential moving average
        of the iterates with this decay (Polyak averaging; the effective decay ramps up as
        min(ema_decay, (1 + t) / (10 + t))). 0 keeps the last iterate. Averaging removes the
        chunk-to-chunk jitter that minibatch gradient noise leaves in the final weights, which
        the closed loop amplifies (docs/results.md).
      grad_clip: global gradient-norm clip.
      chunk: iterations compiled into one device call (the host logs and saves between chunks).
      checkpoint_every: iterations between checkpoints (a multiple of ``chunk``).
      seed: everything random derives from it.
      reset_cost: an environment whose stage cost exceeds this is reset (it has lost the
        reference; for the vehicle 5.0 is about 4 m of lateral error).
      objective: "mean_cost" minimises the batch mean of V (the paper); "mean_log_cost" the mean of
        log V, which has the same minimiser for each state but weighs states by relative rather
        than absolute suboptimality, so near-reference states (tiny V) are not drowned out by
        large recoveries.
      rollout_unroll: steps of the N-step rollout per compiled loop iteration (1 loops, n_max
        unrolls fully: fewer, fused GPU kernels; same values up to float rounding).
      devices: accelerators the environments and minibatch are sharded over (0: all visible);
        changes results only by floating-point reduction order.
      init_from: a run folder whose trained policy (same policy, N_max and parameter shapes; the
        compute dtype may differ) is the starting
        point instead of a random initialisation ("": random), to fine-tune it, e.g. through
        another model or with another objective.
      task: options of the plant's training task (``plants.get_plant(..., task_options)``); for
        the vehicle ``reference_family`` (overrides of ``references.ReferenceFamily``: the mix of
        arc-length, graph and speed-mismatch references) and ``reset_spread`` (scale of the
        reset perturbation). Empty: the plant's defaults.
      physics: options of the plant's model (``plants.resolve(..., model_options)``); for the MJX
        vehicle ``steering_gain_range`` ([low, high]: each training episode's front wheels turn by
        a gain drawn uniformly from it times the command, domain randomisation against steering
        compliance; evaluation runs the nominal gain 1) and the study variants ``tyre_frame`` and
        ``steering_drag`` (``plants.mjx_robots.vehicle_model``). Empty: the nominal model.
    """

    plant: str = "vehicle"
    dynamics: str = "analytic"
    policy: str = "transmpc"
    preset: str = "default"
    n_max: int = 20
    model: dict = field(default_factory=lambda: {"d_embed": 64, "n_heads": 4, "d_ff": 128, "n_layers": 2})
    n_envs: int = 128
    episode_len: int = 100
    buffer_size: int = 50_000
    batch_size: int = 256
    steps: int = 9000
    learning_rate: float = 1e-3
    final_learning_rate: float = 5e-5
    ema_decay: float = 0.0
    grad_clip: float = 1.0
    chunk: int = 200
    checkpoint_every: int = 1000
    seed: int = 0
    reset_cost: float = 5.0
    objective: str = "mean_cost"
    devices: int = 0
    rollout_unroll: int = 1
    init_from: str = ""
    task: dict = field(default_factory=dict)
    physics: dict = field(default_factory=dict)

    def __post_init__(self):
        problems = []
        for name in ("n_max", "n_envs", "episode_len", "buffer_size", "batch_size", "steps", "chunk",
                     "checkpoint_every", "rollout_unroll"):
            if int(getattr(self, name)) < 1:
                problems.append(f"{name} must be >= 1 (got {getattr(self, name)})")
        if self.checkpoint_every % self.chunk:
            problems.append(f"checkpoint_every ({self.checkpoint_every}) must be a multiple of chunk ({self.chunk})")
        if self.steps % self.chunk:
            problems.append(f"steps ({self.steps}) must be a multiple of chunk ({self.chunk})")
        if self.buffer_size < self.n_envs:
            problems.append(f"buffer_size ({self.buffer_size}) must hold at least one step of n_envs ({self.n_envs})")
        if self.objective not in OBJECTIVES:
            problems.append(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.devices < 0:
            problems.append(f"devices must be >= 0 (0: all visible), got {self.devices}")
        if not 0.0 <= self.ema_decay < 1.0:
            problems.append(f"ema_decay must be in [0, 1), got {self.ema_decay}")
        if not self.learning_rate > 0:
            problems.append("learning_rate must be positive")
        for name, example in (("model", '{"d_embed":64,"n_layers":2}'), ("task", '{"reset_spread":1.0}'),
                              ("physics", '{"steering_gain_range":[0.6,1.0]}')):
            if not isinstance(getattr(self, name), dict):
                problems.append(f"{name} must be a JSON object such as {name}={example} (quote it in the shell), "
                                f"got {getattr(self, name)!r}")
        if problems:
            raise ValueError("invalid training config: " + "; ".join(problems))

    def replace(self, **changes) -> "TrainConfig":
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown config option(s): {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "TrainConfig":
        data = json.loads(text)
        unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"config has unknown field(s) {sorted(unknown)}")
        return cls(**data)


# The moving average of the iterates was chosen on the validation paths (docs/results.md): decay
# 0.998 against the last iterate and 0.9995, three seeds of the default preset each.
EMA_DECAY = 0.998

PRESETS: dict[str, dict] = {
    # Sized for a 2-core laptop CPU: about 8-9 minutes, and a controller that tracks sine and dlc.
    # 9 000 iterations, not 6 000: chosen on the validation paths (docs/results.md), worst ratio at
    # N >= 10 1.031 / 1.035 (two seeds) against 1.067.
    "default": {"ema_decay": EMA_DECAY},
    # The paper's scale (d_embed 256, 4 heads, feed-forward 256), for a GPU.
    "paper": {"model": {"d_embed": 256, "n_heads": 4, "d_ff": 256, "n_layers": 3}, "n_envs": 1024,
              "buffer_size": 500_000, "batch_size": 2048, "steps": 20_000, "chunk": 500,
              "checkpoint_every": 2500, "ema_decay": EMA_DECAY},
    # A few seconds of compilation and training: for tests and CLI smoke runs.
    "tiny": {"model": {"d_embed": 16, "n_heads": 2, "d_ff": 16, "n_layers": 1}, "n_max": 8, "n_envs": 16,
             "episode_len": 20, "buffer_size": 2048, "batch_size": 64, "steps": 200, "chunk": 100,
             "checkpoint_every": 100, "ema_decay": 0.9},
}


def parse_overrides(items) -> dict:
    """``["KEY=JSON", ...]`` (the CLIs' ``--set``) as a dict; a value that is not JSON stays a string."""
    overrides = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key] = value
    return overrides


def preset_config(preset: str, **overrides) -> TrainConfig:
    """The config of ``preset`` with ``overrides`` applied (None values are ignored). A plant
    named with its model (``plant="vehicle:mjx"``) is stored as its task and model kind
    (``plant="vehicle", dynamics="mjx"``); a different ``dynamics`` beside it is refused."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {sorted(PRESETS)}")
    values = {**PRESETS[preset], "preset": preset}
    values.update({k: v for k, v in overrides.items() if v is not None})
    if "plant" in values:
        from transmpc_mjx.plants.naming import parse

        ref = parse(values["plant"], values.get("dynamics"))
        values.update(plant=ref.task, dynamics=ref.kind)
    return TrainConfig().replace(**values)
