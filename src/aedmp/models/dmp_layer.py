"""The DMP layer of AE-DMP: the functional DMP core (``aedmp.dmp``) bound to one time grid.

All demonstrations of a dataset share the grid (T frames, unit duration: dt = 1/(T − 1),
τ = 1), hence the kernels, the design matrix and the integrator coefficients; only the
per-demonstration quantities — forcing weights w (B, k, K), start y(0), initial velocity
ẏ(0) and goal g — differ. Every method is differentiable in its tensor inputs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import torch
from torch import nn

from aedmp import dmp as dmp_core


class LatentDMPLayer(nn.Module):
    """DMP over a (B, T, k) latent trajectory on a unit-duration grid of ``n_steps`` (T)
    frames; ``settings`` (:class:`aedmp.dmp.DMPSettings`): kernels ``K``, ``alpha_z``
    (``beta_z = alpha_z / 4``), forcing form (``"paper"`` = eq. 4, or ``"standard"``) and the
    ridge of the least-squares fit (eq. 8).

    Holds no trainable parameters: AE-DMP owns the per-demonstration weights.
    """

    def __init__(self, n_steps: int, settings: dmp_core.DMPSettings | None = None):
        super().__init__()
        self.settings = settings = dmp_core.DMPSettings() if settings is None else settings
        self.n_steps = int(n_steps)
        self.n_kernels = settings.n_kernels
        self.alpha_z = settings.alpha_z
        self.beta_z = self.alpha_z / 4.0
        self.alpha_s = dmp_core.DEFAULT_ALPHA_S
        self.forcing_form = settings.forcing
        self.ridge = settings.ridge
        self.dt = 1.0 / (self.n_steps - 1)
        self.tau = 1.0
        centres = dmp_core.kernel_centres(self.n_kernels, self.alpha_s)
        widths = dmp_core.kernel_widths(centres)
        s = dmp_core.phase(self.n_steps, self.dt, self.tau, self.alpha_s, dtype=torch.float64)
        design = dmp_core.design_matrix(s, centres, widths, settings.forcing)
        for name, value in (("centres", centres), ("widths", widths), ("design", design)):
            self.register_buffer(name, value, persistent=False)

    def forcing_targets(self, y: torch.Tensor) -> torch.Tensor:
        """f_t of eq. 7 for trajectories y (B, T, k), goal = last frame: (B, T, k)."""
        return dmp_core.forcing_targets(y, self.dt, self.tau, self.alpha_z, self.beta_z)

    def initial_velocity(self, y: torch.Tensor) -> torch.Tensor:
        """ẏ(0) of y (B, T, k) by the same derivative scheme as the forcing targets: (B, k)."""
        return dmp_core.derivatives(y[..., :4, :], self.dt)[0][..., 0, :]

    def fit_weights(self, y: torch.Tensor) -> torch.Tensor:
        """Least-squares weights (eq. 8) of trajectories y (B, T, k): (B, k, K)."""
        amplitude = dmp_core.forcing_amplitude(y[..., -1, :], y[..., 0, :], self.forcing_form)
        return dmp_core.fit_forcing_weights(
            self.forcing_targets(y), self.design.to(y.dtype), amplitude, self.ridge
        )

    def forcing(
        self, w: torch.Tensor, y0: torch.Tensor | None = None, goal: torch.Tensor | None = None
    ) -> torch.Tensor:
        """f_s = f(s; w) at the frames (eq. 4): (B, T, k). y0/goal only for ``"standard"``."""
        amplitude = dmp_core.forcing_amplitude(goal, y0, self.forcing_form)
        return dmp_core.forcing_term(w, self.design.to(w.dtype), amplitude)

    def rollout(
        self,
        w: torch.Tensor,
        y0: torch.Tensor,
        goal: torch.Tensor,
        v0: torch.Tensor | None = None,
        n_steps: int | None = None,
        tau: float | None = None,
    ) -> torch.Tensor:
        """Integrate from y0 (B, k) with ẏ(0) = v0 towards goal (B, k): (B, n_steps, k)."""
        tau = self.tau if tau is None else float(tau)
        if v0 is not None and tau != self.tau:
            v0 = v0 * (self.tau / tau)  # keep the scaled velocity τẏ, as aedmp.dmp.DMP.predict
        return dmp_core.rollout(
            w,
            y0,
            goal,
            self.n_steps if n_steps is None else int(n_steps),
            self.dt,
            tau,
            **self._integrator(),
            initial_velocity=v0,
        )

    def _integrator(self) -> dict:
        """The constants :func:`aedmp.dmp.rollout` integrates with, as keyword arguments."""
        return {
            "alpha_z": self.alpha_z,
            "beta_z": self.beta_z,
            "alpha_s": self.alpha_s,
            "centres": self.centres,
            "widths": self.widths,
            "forcing": self.forcing_form,
        }

    def linear_operators(self, dtype: torch.dtype = torch.float64) -> dict[str, torch.Tensor]:
        """The layer's maps along the frame axis, as matrices for one batched training step.

        Everything AE-DMP's loss reads from a latent trajectory y (…, T, k) is linear in y
        and in the (amplitude-scaled) weights a·w (…, k, K)::

            rollout ỹ = from_y @ y + from_w @ (a·w)ᵀ      (start, ẏ(0) and goal read from y)
            f_t       = targets @ y                         (eq. 7, goal = last frame)
            f_s       = design @ (a·w)ᵀ                     (eq. 4)

        Returns ``from_y`` (T, T), ``from_w`` (T, K), ``targets`` (T, T), ``design`` (T, K):
        the impulse responses of :meth:`rollout`, :meth:`forcing_targets` and
        :meth:`initial_velocity` themselves, so the matrices cannot drift from them.
        """
        n = self.n_steps
        frames = torch.eye(n, dtype=torch.float64)[None]  # T "channels", one impulse each
        coefficients = dmp_core.rollout_coefficients(n, self.dt, self.tau, **self._integrator())
        velocity = self.initial_velocity(frames)[0]  # (T,): ẏ(0) = velocity @ y
        from_y = (
            coefficients[:, :1] * frames[0, 0]
            + coefficients[:, 1:2] * velocity
            + coefficients[:, 2:3] * frames[0, -1]
        )
        operators = {
            "from_y": from_y,
            "from_w": coefficients[:, 3:],
            "targets": self.forcing_targets(frames)[0],
            "design": self.design.to(torch.float64),
        }
        return {k: v.to(dtype=dtype, device=self.design.device) for k, v in operators.items()}


class LatentDMPModel(nn.Module, ABC):
    """Base of every latent-DMP model (AE-DMP, its λ = 0 ablation, the sparse AE-DMP, VAE-DMP):
    an encoder/decoder network held under ``network_name``, a DMP layer, and one forcing-
    weight set w_i (k, K) per training demonstration ("one w for one demonstration").

    A subclass gives :meth:`latent_mean` (the deterministic latent trajectory the DMP reads:
    the autoencoder's code at test time, or the VAE's posterior mean), its ``forward`` and
    its ``loss_terms_of``, and names its ``forward``'s outputs in :attr:`outputs`; the DMP
    part of both models is here, once.
    """

    #: The names :meth:`reconstruct` gives the outputs of ``forward``, in order.
    outputs = ("reconstruction", "latent_rollout", "latent", "forcing_targets", "forcing")

    def __init__(
        self,
        network_name: str,
        network: nn.Module,
        n_demos: int,
        dmp: LatentDMPLayer,
        lambda_forcing: float,
    ):
        super().__init__()
        setattr(self, network_name, network)  # registered first: the state_dict's order
        self.dmp = dmp
        self.lambda_forcing = float(lambda_forcing)
        self.forcing_weights = nn.Parameter(torch.zeros(n_demos, network.latent_dim, dmp.n_kernels))

    @abstractmethod
    def latent_mean(self, x: torch.Tensor) -> torch.Tensor:
        """The deterministic latent trajectories (B, T, k) of x (B, T, d)."""

    @torch.no_grad()
    def init_forcing_weights(self, x: torch.Tensor) -> None:
        """DMP pre-training: least-squares weights (eq. 8) of the latent trajectories of x."""
        self.forcing_weights.copy_(self.dmp.fit_weights(self.latent_mean(x)))

    def dmp_outputs(self, y: torch.Tensor, demo_index: torch.Tensor) -> tuple:
        """The DMP layer on latent trajectories y (B, T, k) with demonstrations
        ``demo_index``' weights: rollout ỹ from y(0) with y's initial velocity towards the
        goal y(T−1), forcing targets f_t (eq. 7) and forcing term f_s (eq. 4), each (B, T, k)."""
        w = self.forcing_weights[demo_index]
        y0, goal = y[:, 0], y[:, -1]
        rollout = self.dmp.rollout(w, y0, goal, self.dmp.initial_velocity(y))
        return rollout, self.dmp.forcing_targets(y), self.dmp.forcing(w, y0, goal)

    def loss_terms(self, x: torch.Tensor, demo_index: torch.Tensor, *noise) -> dict:
        """Each loss term as a per-demonstration mean (sums over frames and units);
        ``noise``: the model's random draw (a generator, or the VAE's ε)."""
        return self.loss_terms_of(x, self(x, demo_index, *noise))

    @abstractmethod
    def loss_terms_of(self, x: torch.Tensor, outputs: tuple) -> dict:
        """Each loss term of ``outputs`` = ``self(x, …)``, as a per-demonstration mean."""

    @torch.no_grad()
    def reconstruct(self, x: torch.Tensor, demo_index: torch.Tensor) -> dict:
        """Evaluation, in eval mode (the autoencoder without masking and with the (1 − p)
        scaling; the VAE with ε = 0): the decoded DMP rollout and the latents, by name."""
        was_training = self.training
        self.eval()
        outputs = self(x, demo_index)
        self.train(was_training)
        return dict(zip(self.outputs, outputs))
