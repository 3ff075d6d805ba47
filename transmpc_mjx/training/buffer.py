"""An on-device ring buffer of simulation states with their reference windows."""
from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    states: jax.Array      # (capacity, n_s) simulation states
    references: jax.Array  # (capacity, n_max, n_ref) tokens r_{t+1..t+n_max} of each state
    size: jax.Array        # () int32, filled rows
    pointer: jax.Array     # () int32, next row to write

    @classmethod
    def empty(cls, capacity: int, n_s: int, n_max: int, n_ref: int) -> "ReplayBuffer":
        return cls(states=jnp.zeros((capacity, n_s)), references=jnp.zeros((capacity, n_max, n_ref)),
                   size=jnp.zeros((), jnp.int32), pointer=jnp.zeros((), jnp.int32))

    @property
    def capacity(self) -> int:
        return self.states.shape[0]

    def add(self, states, references) -> "ReplayBuffer":
        """Append a batch of rows, overwriting the oldest once full."""
        rows = (self.pointer + jnp.arange(states.shape[0])) % self.capacity
        return ReplayBuffer(states=self.states.at[rows].set(states),
                            references=self.references.at[rows].set(references),
                            size=jnp.minimum(self.size + states.shape[0], self.capacity),
                            pointer=(self.pointer + states.shape[0]) % self.capacity)

    def sample(self, key, batch_size: int):
        """Uniform minibatch of (states, references) from the filled part."""
        rows = jax.random.randint(key, (batch_size,), 0, self.size)
        return self.states[rows], self.references[rows]
