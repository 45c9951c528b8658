"""FlowMatchingConfig: sizes, conditioning and sampling of the reference flow-matching policy."""
from __future__ import annotations

from pydantic import ConfigDict, Field, model_validator
from equitac_sdk.configuration import EquitacConfig


class FlowMatchingConfig(EquitacConfig):
    """The paper's base policy pi_b (Sec. "Flow Matching Policy"), small enough for a CPU.

    state_dim: proprioception width (batch key "observation.state", (B, state_dim)).
    action_dim: D, width of one action; chunk_size: m, steps per chunk.
    image_feature_dim / tactile_feature_dim: widths of optional conditioning
        vectors ("observation.image_features", "observation.tactile_features");
        0 leaves that input out (e.g. the "without tactile" baseline).
    hidden_dim, n_layers: the velocity MLP; time_embedding_dim: sinusoidal t features.
    n_euler_steps: N of x_{i+1} = x_i + v(x_i, i/N, c) / N at sampling time.
    noise_std: sigma of x_0 ~ N(0, sigma^2 I), in normalised action units.
    n_action_steps: actions select_action serves from one chunk before asking for the next.
    relative_dims: the first k action dims are the same quantities as the first
        k state dims (the current pose and gripper); they are predicted as
        offsets from the state, which a small network learns far more easily
        than absolute poses (0: absolute actions).
    min_std: the smallest std a normalised input or output dim gets (in its
        own units). A dim that barely moves in the demonstrations (a TCP
        quaternion held at one orientation: std ~1e-4) would otherwise turn a
        1e-3 deviation at run time into a 10-sigma input, and the policy's
        output into noise. Dims that never change (std <= 1e-6) get std 1.
    state_min_std: per state dim floors instead of min_std for the state
        (None: min_std everywhere), e.g. a larger one for an orientation the
        demonstrations hold fixed but a residual correction turns at run time.
    tactile_min_std: floor of the tactile features' std instead of min_std
        (None: min_std). Features that carry no information in canonical
        demonstrations (noise components of a tactile encoder) would otherwise
        turn a small deviation of the contact at run time into a many-sigma input.
    learning_rate, batch_size, training_steps, seed: training (training.py).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    state_dim: int = Field(default=8, ge=1)
    action_dim: int = Field(default=7, ge=1)
    chunk_size: int = Field(default=8, ge=1)
    image_feature_dim: int = Field(default=2, ge=0)
    tactile_feature_dim: int = Field(default=0, ge=0)
    hidden_dim: int = Field(default=128, ge=8)
    n_layers: int = Field(default=3, ge=1)
    time_embedding_dim: int = Field(default=32, ge=2)
    n_euler_steps: int = Field(default=10, ge=1)
    noise_std: float = Field(default=1.0, gt=0.0)
    n_action_steps: int = Field(default=4, ge=1)
    relative_dims: int = Field(default=7, ge=0)
    min_std: float = Field(default=1e-6, ge=0.0)
    state_min_std: tuple[float, ...] | None = None
    tactile_min_std: float | None = Field(default=None, ge=0.0)
    learning_rate: float = Field(default=3e-3, gt=0.0)
    batch_size: int = Field(default=128, ge=1)
    training_steps: int = Field(default=3000, ge=1)
    seed: int = 0

    @model_validator(mode="after")
    def _check(self):
        if self.n_action_steps > self.chunk_size:
            raise ValueError(f"n_action_steps {self.n_action_steps} > chunk_size {self.chunk_size}; "
                             "expected to serve at most one chunk's actions")
        if self.relative_dims > min(self.state_dim, self.action_dim):
            raise ValueError(f"relative_dims {self.relative_dims} > min(state_dim, action_dim); expected the "
                             "first relative_dims state and action dims to be the same quantities")
        if self.state_min_std is not None and (len(self.state_min_std) != self.state_dim
                                               or min(self.state_min_std) < 0):
            raise ValueError(f"state_min_std has {len(self.state_min_std)} entries (min "
                             f"{min(self.state_min_std, default=0)}); expected state_dim = {self.state_dim} floors >= 0")
        if self.time_embedding_dim % 2:
            raise ValueError(f"time_embedding_dim {self.time_embedding_dim} is odd; expected an even number "
                             "(sin and cos pairs)")
        return self
