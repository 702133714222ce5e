"""The training engine of every latent-DMP model: M models of one architecture trained as
one batched computation, with hand-written gradients.

Notation
--------
M models are stacked along a leading axis: every parameter is a tensor (M, …) named as in
the models' ``named_parameters`` (``weights.0``, ``encoder_biases.0``, ``decoder_biases.0``,
… of a tied network; ``logvar_weight``/``logvar_bias`` of a Gaussian latent;
``forcing_weights`` (M, N, k, K) of a DMP layer; a prefix such as ``autoencoder.`` where
the network is a sub-module).

Tied network (the denoising autoencoder of eq. 1–2, the VAE of ``models.vaedmp``), layer
sizes s_0 = d, s_1, …, s_L = k, weights W_l (s_{l+1}, s_l):
    encoder  h_0 = x,  h_{l+1} = tanh(h_l W_lᵀ + b_l)            (the last layer: the latent)
    decoder  g_L = y,  g_l = tanh(g_{l+1} W_l + b'_l),  z = g_0
A Gaussian latent replaces the last encoder layer by μ = tanh(h_{L−1} W_{L−1}ᵀ + b_{L−1})
and log σ² = h_{L−1} W_vᵀ + b_v.

DMP layer (``LatentDMPLayer.linear_operators``): with a = amplitude (1 for the paper's
forcing), w̄ = (a·w)ᵀ (M, N, K, k) and y (M, N, T, k) the latent trajectories,
    ỹ = F_y y + F_w w̄,   f_t = F_t y,   f_s = Φ w̄        (all along the frame axis T).

Why hand-written: the networks are tiny (50-36-20-5), so autograd's per-operation
bookkeeping cost as much as the arithmetic (``benchmarks/bench_training.py``). Every stage
below computes its loss terms and their gradients in one forward and one backward sweep
of batched products; the update is Adam (or SGD) over the stacked tensors
(:class:`StackedOptimizer`), the learning rate cosine-annealed from ``lr`` to 0. The gradients are those of the models' own
``loss_terms`` (autograd on the modules) to rounding: tests/test_engine.py checks each
stage against autograd.

Each model's loss depends on its own slice of the parameters only, so each model follows
the trajectory it would follow alone.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from aedmp.dmp import DEFAULT_AMPLITUDE_FLOOR, forcing_amplitude

Tensor = torch.Tensor

#: Epochs between two progress lines in a training log (the first and last always appear).
LOG_EVERY = 100

#: The loss terms each stage records, in order (the last is what is minimised).
AE_TERMS = ("reconstruction",)
AEDMP_TERMS = ("reconstruction", "forcing", "sparsity", "total")
VAE_TERMS = ("reconstruction", "kl", "total")
VAEDMP_TERMS = ("reconstruction", "kl", "forcing", "total")


# ---------------------------------------------------------------- set-up


def resolve_device(name: str = "auto") -> torch.device:
    """``auto`` → CUDA when available, else CPU; ``cpu``/``cuda`` as given."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("training.device is 'cuda' but no CUDA device is available")
    return torch.device(name)


def seed_everything(seed: int, device: torch.device | str = "cpu") -> None:
    """Seed python, numpy and torch (each model's own draws come from :func:`generator`).

    On CUDA torch is told to use deterministic algorithms. On CPU every operation the
    engine runs is deterministic already, and the call would cost each training job 2–4 s
    (it imports torch's compiler stack)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    if torch.device(device).type == "cuda":
        torch.use_deterministic_algorithms(True, warn_only=True)


def generator(seed: int) -> torch.Generator:
    """A CPU generator seeded with ``seed`` (CPU draws are the same numbers on every device)."""
    return torch.Generator().manual_seed(int(seed))


OPTIMIZERS = ("adam", "sgd")


class StackedOptimizer:
    """Adam (torch's defaults: β = (0.9, 0.999), ε = 1e-8) or SGD with momentum 0.9 over the
    stacked tensors, with the learning rate cosine-annealed from ``lr`` to 0 over ``epochs``.

    The same arithmetic as ``torch.optim.Adam``/``SGD(momentum=0.9)`` with ``foreach=True``
    and ``CosineAnnealingLR`` (closed form rather than torch's recursion, equal to rounding),
    written out because torch's optimisers import its compiler stack on their first step:
    2.5 s of start-up in every training job, longer than most jobs' training.
    """

    def __init__(self, name: str, tensors: Sequence[Tensor], lr: float, epochs: int):
        if name not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {name!r} (expected 'adam' or 'sgd')")
        self.name, self.tensors, self.base_lr = name, list(tensors), float(lr)
        self.epochs = max(int(epochs), 1)
        self.lr, self.steps = self.base_lr, 0
        self.first = [torch.zeros_like(t) for t in self.tensors]
        self.second = [torch.zeros_like(t) for t in self.tensors] if name == "adam" else None

    @torch.no_grad()
    def step(self, grads: Sequence[Tensor]) -> None:
        """One update of every tensor from its gradient (same order as the tensors)."""
        self.steps += 1
        grads = list(grads)
        if self.name == "sgd":
            if self.steps == 1:
                torch._foreach_copy_(self.first, grads)
            else:
                torch._foreach_mul_(self.first, 0.9)
                torch._foreach_add_(self.first, grads)
            torch._foreach_add_(self.tensors, self.first, alpha=-self.lr)
            return
        beta1, beta2 = 0.9, 0.999
        torch._foreach_lerp_(self.first, grads, 1 - beta1)
        torch._foreach_mul_(self.second, beta2)
        torch._foreach_addcmul_(self.second, grads, grads, 1 - beta2)
        bias1, bias2 = 1 - beta1**self.steps, 1 - beta2**self.steps
        denominator = torch._foreach_sqrt(self.second)
        torch._foreach_div_(denominator, bias2**0.5)
        torch._foreach_add_(denominator, 1e-8)
        torch._foreach_addcdiv_(self.tensors, self.first, denominator, -self.lr / bias1)

    def end_epoch(self, epoch: int) -> None:
        """The learning rate of epoch ``epoch + 1`` (cosine annealing to 0 at ``epochs``)."""
        self.lr = self.base_lr * (1 + math.cos(math.pi * (epoch + 1) / self.epochs)) / 2


def fold_seed_batch(fold_sequences, seeds: Sequence[int], device: str):
    """The set-up every batched training run shares: the training sets (the folds of a
    leave-one-out study, or one set; each (N, T, d) numpy) checked for one shape, the
    device resolved and seeded with ``seeds[0]``. Returns ``(device, xs, generators)``:
    one float64 tensor (N, T, d) per fold on the device, one generator per model.

    Models are laid out fold-major, then seed: model ``f · len(seeds) + s`` is fold f's of
    seed ``seeds[s]`` and draws from a fresh generator of that seed, in the order a model
    trained alone on fold f draws, so it equals that model.
    """
    if not len(fold_sequences):
        raise ValueError("no training set")
    shapes = {tuple(np.shape(x)) for x in fold_sequences}
    if len(shapes) != 1:
        raise ValueError(f"folds trained as one batch need data of one shape, got {sorted(shapes)}")
    dev = resolve_device(device)
    seed_everything(seeds[0], dev)
    xs = [torch.as_tensor(np.asarray(x), dtype=torch.float64).to(dev) for x in fold_sequences]
    return dev, xs, [generator(seed) for _ in xs for seed in seeds]


def batch_data(sets: Sequence[Tensor], folds: Sequence[int]) -> Tensor:
    """The data of a batch whose model ``m`` trains on ``sets[folds[m]]``: the one set,
    shared, when there is one; else the sets stacked along a leading model axis (M, …)."""
    return sets[0] if len(sets) == 1 else torch.stack([sets[f] for f in folds])


def glorot_tanh_(matrices: Sequence[Tensor], generator: torch.Generator | None) -> None:
    """Glorot-uniform weights with tanh's gain, drawn from ``generator`` (not the global
    one, so that runs are reproducible), in place."""
    gain = nn.init.calculate_gain("tanh")
    with torch.no_grad():
        for w in matrices:
            bound = gain * (6.0 / (w.shape[0] + w.shape[1])) ** 0.5
            w.copy_(torch.rand(w.shape, generator=generator, dtype=w.dtype) * 2 * bound - bound)


def restored(model: nn.Module, checkpoint: dict) -> nn.Module:
    """``model`` in float64 with the checkpoint's ``state_dict``, in eval mode."""
    model = model.double()
    model.load_state_dict(checkpoint["state_dict"])
    return model.eval()


PRECISIONS = {"float32": torch.float32, "float64": torch.float64}


def dtype_of(precision: str) -> torch.dtype:
    """The torch dtype of a ``precision`` setting ("float32" or "float64")."""
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r} (expected one of {sorted(PRECISIONS)})")
    return PRECISIONS[precision]


def stack_parameters(
    models: Sequence[nn.Module], dtype: torch.dtype | None = None
) -> dict[str, Tensor]:
    """The models' parameters stacked along a new leading axis (one slice per model), in
    ``dtype`` (default: the models' own); :func:`optimise` copies them back."""
    return {
        name: torch.stack([dict(m.named_parameters())[name].detach() for m in models])
        .to(dtype)
        .clone()
        for name, _ in models[0].named_parameters()
    }


# ---------------------------------------------------------------- histories


@dataclass
class History:
    """Per-epoch losses (each a dict of loss terms)."""

    epochs: list[dict] = field(default_factory=list)


def _progress(iterable, desc: str):
    """A progress bar on stderr (tqdm, at most one line every 5 s)."""
    from tqdm import tqdm  # imported when training starts, not with the module

    return tqdm(iterable, desc=desc, mininterval=5.0, leave=False)


def reported(epoch: int, epochs: int) -> bool:
    """Whether ``epoch`` gets a progress line (the first, every LOG_EVERY-th, the last)."""
    return epoch == 0 or epoch == epochs - 1 or (epoch + 1) % LOG_EVERY == 0


def _histories(rows: Tensor, names: Sequence[str]) -> list[History]:
    """Per-model histories from an (E, len(names), M) tensor of loss terms."""
    values = rows.tolist()  # one conversion, not one per value
    return [
        History(
            [
                {"epoch": epoch, **{name: row[j][s] for j, name in enumerate(names)}}
                for epoch, row in enumerate(values)
            ]
        )
        for s in range(rows.shape[-1])
    ]


# ---------------------------------------------------------------- the tied network


def _tanh_affine(bias: Tensor, x: Tensor, w: Tensor) -> Tensor:
    """tanh(x w + b) of stacked operands (M, n, ·), as 2σ(2a) − 1: torch's CPU sigmoid is
    about 3× faster than its tanh, and the two agree to rounding."""
    return torch.baddbmm(bias, x, w, beta=2.0, alpha=2.0).sigmoid_().mul_(2.0).sub_(1.0)


def _tanh_grad(grad_out: Tensor, out: Tensor) -> Tensor:
    """grad_out · (1 − out²) with 1 − out² formed in place (−out² + 1 is exact, so the same
    numbers). The product is a new tensor on purpose: it takes ``grad_out``'s memory layout
    (a permuted view where the DMP layer's backward returns one), and the next batched
    product's rounding depends on its operands' layout."""
    derivative = out * out
    return grad_out * derivative.neg_().add_(1.0)


class TiedNetwork:
    """Forward and backward sweeps of M stacked tied tanh networks (module docstring).

    ``params`` is a stacked parameter dict (:func:`stack_parameters`), read under ``prefix``;
    ``gaussian`` adds the log-variance head. :meth:`encode` and :meth:`decode` keep the
    activations that :meth:`backward_encode` and :meth:`backward_decode` need; the backward
    sweeps add the parameter gradients into ``grads`` (a dict of the same names).
    """

    def __init__(self, params: dict[str, Tensor], prefix: str = "", gaussian: bool = False):
        self.n_layers = sum(1 for name in params if name.startswith(f"{prefix}weights."))
        self.names = {
            kind: [f"{prefix}{kind}.{i}" for i in range(self.n_layers)]
            for kind in ("weights", "encoder_biases", "decoder_biases")
        }
        self.params = params
        self.gaussian = gaussian
        self.logvar_names = (f"{prefix}logvar_weight", f"{prefix}logvar_bias")

    def _p(self, kind: str, layer: int) -> Tensor:
        return self.params[self.names[kind][layer]]

    def encode(self, x: Tensor, first_scale: float = 1.0):
        """x (M or 1, n, d) → y (M, n, k); with ``gaussian``, (μ, log σ²). ``first_scale``
        multiplies W_1 where it meets the input (1 − p: the autoencoder at test time)."""
        self._scale = first_scale
        hs = [x]
        last = self.n_layers - 1
        for layer in range(self.n_layers):
            if self.gaussian and layer == last:
                break
            w = self._p("weights", layer)
            if layer == 0 and first_scale != 1.0:
                w = w * first_scale
            b = self._p("encoder_biases", layer)
            hs.append(_tanh_affine(b[:, None, :], hs[-1].expand(len(b), -1, -1), w.transpose(1, 2)))
        self._hs = hs
        if not self.gaussian:
            return hs[-1]
        h = hs[-1]
        w, b = self._p("weights", last), self._p("encoder_biases", last)
        mu = _tanh_affine(b[:, None, :], h, w.transpose(1, 2))
        wv, bv = (self.params[name] for name in self.logvar_names)
        logvar = torch.baddbmm(bv[:, None, :], h, wv.transpose(1, 2))
        self._mu = mu
        return mu, logvar

    def decode(self, y: Tensor) -> Tensor:
        """y (M, n, k) → z (M, n, d)."""
        gs = [y]
        for layer in reversed(range(self.n_layers)):
            w, b = self._p("weights", layer), self._p("decoder_biases", layer)
            gs.append(_tanh_affine(b[:, None, :], gs[-1], w))
        self._gs = gs  # gs[j] is the input of decoder layer n_layers − 1 − j
        return gs[-1]

    def backward_decode(self, grad_z: Tensor, grads: dict[str, Tensor]) -> Tensor:
        """∂/∂y from ∂/∂z (both (M, n, ·)); the decoder's parameter gradients into ``grads``."""
        gs = self._gs
        grad_c = _tanh_grad(grad_z, gs[-1])
        for j, layer in enumerate(range(self.n_layers)):
            g_in = gs[-2 - j]
            grads[self.names["decoder_biases"][layer]] = grad_c.sum(1)
            grads[self.names["weights"][layer]] = g_in.transpose(1, 2) @ grad_c
            grad_in = grad_c @ self._p("weights", layer).transpose(1, 2)
            if layer < self.n_layers - 1:
                grad_c = _tanh_grad(grad_in, g_in)
        return grad_in

    def backward_encode(
        self, grad_y: Tensor, grads: dict[str, Tensor], grad_logvar: Tensor | None = None
    ) -> None:
        """Add the encoder's parameter gradients from ∂/∂y (∂/∂μ and ∂/∂log σ² with
        ``gaussian``) into ``grads`` (after :meth:`backward_decode`, which sets them)."""
        hs = self._hs
        last = self.n_layers - 1
        layer = last
        if self.gaussian:
            h = hs[-1]
            grad_a = _tanh_grad(grad_y, self._mu)
            wv_name, bv_name = self.logvar_names
            grads[wv_name] = grad_logvar.transpose(1, 2) @ h
            grads[bv_name] = grad_logvar.sum(1)
            grads[self.names["encoder_biases"][last]] = grad_a.sum(1)
            name = self.names["weights"][last]
            grads[name] = torch.baddbmm(grads[name], grad_a.transpose(1, 2), h)
            grad_h = grad_a @ self._p("weights", last) + grad_logvar @ self.params[wv_name]
            layer = last - 1
        else:
            grad_h = grad_y
        while layer >= 0:
            out, inp = hs[layer + 1], hs[layer]
            grad_a = _tanh_grad(grad_h, out)
            grads[self.names["encoder_biases"][layer]] = grad_a.sum(1)
            name = self.names["weights"][layer]
            grad_w = grad_a.transpose(1, 2) @ inp
            if layer == 0 and self._scale != 1.0:
                grad_w = grad_w * self._scale
            grads[name] = grads[name] + grad_w
            if layer > 0:
                grad_h = grad_a @ self._p("weights", layer)
            layer -= 1


# ---------------------------------------------------------------- the DMP layer


class LinearDMP:
    """ỹ, f_t and f_s of M stacked models' DMP layers, and their backward sweep
    (module docstring); ``operators`` from :meth:`LatentDMPLayer.linear_operators`.

    The maps act along the frame axis, so every model, demonstration and unit is one
    column: y is laid out as (T, M·N·k) and both outputs come from one product,
    [ỹ; f_t − f_s] = [F_y; F_t] y + [F_w; −Φ] w̄, instead of M·N products with k columns.
    """

    def __init__(self, operators: dict[str, Tensor], forcing_form: str):
        self.from_y = torch.cat([operators["from_y"], operators["targets"]])  # (2T, T)
        self.from_w = torch.cat([operators["from_w"], -operators["design"]])  # (2T, K)
        self.from_y_t, self.from_w_t = self.from_y.T.contiguous(), self.from_w.T.contiguous()
        self.form = forcing_form
        self.floor = DEFAULT_AMPLITUDE_FLOOR  # the DMP layer's (LatentDMPLayer.forcing)

    def forward(self, y: Tensor, w: Tensor) -> tuple[Tensor, Tensor]:
        """y (M, N, T, k), w (M, N, k, K) → ỹ (M, N, T, k) and f_t − f_s (M, N, T, k)."""
        amplitude = forcing_amplitude(y[:, :, -1], y[:, :, 0], self.form, self.floor)
        self._w, self._amplitude = w, amplitude
        if amplitude is not None:  # the floored entries are constants: no gradient
            self._unfloored = (y[:, :, -1] - y[:, :, 0]).abs() >= self.floor
        w_eff = w if amplitude is None else w * amplitude[..., None]
        self._shape = m, n, t, k = y.shape
        columns = y.permute(2, 0, 1, 3).reshape(t, -1)
        weights = w_eff.permute(3, 0, 1, 2).reshape(w.shape[-1], -1)
        out = torch.addmm(self.from_y @ columns, self.from_w, weights).reshape(2, t, m, n, k)
        out = out.permute(0, 2, 3, 1, 4)
        return out[0], out[1]

    def backward(self, grad_rollout: Tensor, grad_residual: Tensor) -> tuple[Tensor, Tensor]:
        """(∂/∂y, ∂/∂w) from ∂/∂ỹ and ∂/∂(f_t − f_s)."""
        m, n, t, k = self._shape
        grads = torch.stack([grad_rollout, grad_residual]).permute(0, 3, 1, 2, 4).reshape(2 * t, -1)
        grad_y = (self.from_y_t @ grads).reshape(t, m, n, k).permute(1, 2, 0, 3)
        grad_w = (self.from_w_t @ grads).reshape(-1, m, n, k).permute(1, 2, 3, 0)
        if self._amplitude is not None:
            grad_amplitude = (grad_w * self._w).sum(-1) * self._unfloored
            grad_w = grad_w * self._amplitude[..., None]
            grad_y = grad_y.contiguous()
            grad_y[:, :, -1] += grad_amplitude
            grad_y[:, :, 0] -= grad_amplitude
        return grad_y, grad_w


# ---------------------------------------------------------------- the stages


def kl_to_standard_normal(mu: Tensor, logvar: Tensor) -> Tensor:
    """KL(N(μ, diag σ²) ‖ N(0, I)) per element: ½ (μ² + σ² − 1 − log σ²)."""
    return 0.5 * (mu**2 + logvar.exp() - 1.0 - logvar)


class Draws:
    """The random draws of M models, model s's from ``generators[s]``.

    Generators in the same state draw the same numbers, and the engine makes the same calls
    on every model's generator: the folds of a leave-one-out batch share each seed (13
    walking folds, 3 seeds: 39 generators in 3 states), so each state draws once and its
    numbers are copied to the models that share it (drawing them one by one was a third of
    a fold batch's pre-training time). After every :meth:`each` the sharing generators get
    the drawing one's state, so every generator ends where drawing alone leaves it.
    """

    def __init__(self, generators: Sequence[torch.Generator]):
        self.generators = list(generators)
        first: dict[bytes, int] = {}
        self.source = [
            first.setdefault(bytes(g.get_state().numpy()), s) for s, g in enumerate(generators)
        ]
        self.drawing = sorted(set(self.source))
        rank = {s: j for j, s in enumerate(self.drawing)}
        self.position = torch.tensor([rank[s] for s in self.source])
        self.shared = len(self.drawing) < len(self.generators)

    def each(self, draw: Callable[[torch.Generator], Tensor]) -> Tensor:
        """(M, …): ``draw(generators[s])`` for every model s, computed once per state."""
        drawn = torch.stack([draw(self.generators[s]) for s in self.drawing])
        if not self.shared:
            return drawn
        for s, source in enumerate(self.source):
            if source != s:
                self.generators[s].set_state(self.generators[source].get_state())
        return drawn.index_select(0, self.position)


def noise(draws: Draws, shape, like: Tensor) -> Tensor:
    """ε (M, *shape) ~ N(0, I): model s's slice from its generator (:class:`Draws`), drawn
    in float64 on CPU (the numbers a model trained alone draws, on every device and in
    every precision), in ``like``'s dtype and device."""
    eps = draws.each(lambda g: torch.randn(tuple(shape), generator=g, dtype=torch.float64))
    return eps.to(device=like.device, dtype=like.dtype)


def masks(draws: Draws, shape, masking_p: float, like: Tensor) -> Tensor:
    """Keep masks (M, *shape) of the masking noise of eq. 2 (1: the input stays, with
    probability 1 − p): model s's from its generator (:class:`Draws`), drawn in float64 on
    CPU as :meth:`TiedDenoisingAutoencoder.corrupt` draws them, in ``like``'s dtype/device."""
    keep = draws.each(
        lambda g: torch.rand(tuple(shape), generator=g, dtype=torch.float64) >= masking_p
    )
    return keep.to(device=like.device, dtype=like.dtype)


def denoising_updates(params, frames: Tensor, *, masking_p: float, batch_size: int, generators):
    """Eq. 2: minibatches of shuffled frames with masking noise, each model its own draws
    from ``generators[s]`` (a permutation per epoch, then a mask per minibatch, in the
    order a model trained alone draws them). ``frames`` (n, d) shared or (M, n, d).

    Returns ``updates()``, an iterator over one epoch's minibatches: each sets the
    gradients of the mean ‖x − z‖² over the minibatch and yields (terms (1, M), size)."""
    net = TiedNetwork(params)
    draws = Draws(generators)
    per_model = frames.ndim == 3
    n = frames.shape[-2]
    model_index = torch.arange(len(generators), device=frames.device)[:, None]
    flat_frames = frames.reshape(-1, frames.shape[-1])

    def updates() -> Iterator[tuple[Tensor, dict, int]]:
        orders = draws.each(lambda g: torch.randperm(n, generator=g)).to(frames.device)
        for start in range(0, n, batch_size):
            picked = orders[:, start : start + batch_size]
            # (M, b, d) as one row gather of the flattened frames: advanced indexing with
            # two index tensors costs twice as much for the same copy.
            rows = picked + model_index * n if per_model else picked
            batch = flat_frames.index_select(0, rows.reshape(-1)).reshape(*picked.shape, -1)
            b = batch.shape[1]
            z = net.decode(net.encode(batch * masks(draws, batch.shape[1:], masking_p, batch)))
            residual = z - batch
            loss = (residual * residual).sum(dim=(1, 2)) / b
            grads: dict[str, Tensor] = {}
            grad_y = net.backward_decode(residual * (2.0 / b), grads)
            net.backward_encode(grad_y, grads)
            yield loss[None], grads, b

    return updates


def aedmp_updates(
    params,
    sequences: Tensor,
    operators,
    *,
    forcing_form,
    first_scale,
    lambdas,
    etas,
    masking_p: float = 0.0,
    generators: Sequence[torch.Generator] | None = None,
):
    """Eq. 9 (+ eq. 10): full batch of whole sequences (N, T, d) shared or (M, N, T, d);
    each model its own λ and η ((M,) tensors). Terms :data:`AEDMP_TERMS`,
    per-demonstration means.

    Two readings of the encoder's input (``training.finetune_masking``): ``generators``
    None: the autoencoder as at test time, every joint present and W_1 scaled by
    ``first_scale`` (= 1 − p); ``generators`` given (one per model) and ``masking_p`` > 0:
    the masking noise of eq. 2 ("rewritten from (2) and (8)"), a fresh mask (N, T, d) each
    epoch from model s's generator (:func:`masks`), W_1 unscaled. The reconstruction is
    compared with the clean x either way; the DMP layer reads the encoder output of the
    masked input (start, goal, f_t), as the model's own ``loss_terms`` in train mode."""
    net = TiedNetwork(params, "autoencoder.")
    dmp = LinearDMP(operators, forcing_form)
    n_models = len(lambdas)
    n_demos, n_steps, d = sequences.shape[-3:]
    x = sequences.reshape(-1, n_demos * n_steps, d)
    lam = lambdas[:, None, None, None]
    eta = etas[:, None, None, None]
    masked = generators is not None and masking_p > 0.0
    if masked and len(generators) != n_models:
        raise ValueError(f"{len(generators)} generators for {n_models} models")
    draws = Draws(generators) if masked else None

    def encoder_input() -> tuple[Tensor, float]:
        if not masked:
            return x, first_scale
        keep = masks(draws, (n_demos, n_steps, d), masking_p, x)
        return x * keep.reshape(n_models, n_demos * n_steps, d), 1.0

    def updates():
        x_in, scale = encoder_input()
        y = net.encode(x_in, scale).reshape(n_models, n_demos, n_steps, -1)
        rollout, residual = dmp.forward(y, params["forcing_weights"])
        z = net.decode(rollout.reshape(n_models, n_demos * n_steps, -1))
        error = z - x
        reconstruction = (error * error).sum(dim=(1, 2)) / n_demos
        forcing = (residual * residual).sum(dim=(1, 2, 3)) / n_demos
        sparsity = rollout.abs().sum(dim=(1, 2, 3)) / n_demos
        total = reconstruction + lambdas * forcing + etas * sparsity
        grads: dict[str, Tensor] = {}
        grad_rollout = net.backward_decode(error * (2.0 / n_demos), grads).reshape(rollout.shape)
        grad_rollout = grad_rollout + eta * torch.sign(rollout) / n_demos
        grad_y, grads["forcing_weights"] = dmp.backward(
            grad_rollout, residual * (2.0 * lam / n_demos)
        )
        net.backward_encode(grad_y.reshape(n_models, n_demos * n_steps, -1), grads)
        yield torch.stack([reconstruction, forcing, sparsity, total]), grads, 1

    return updates


def vae_updates(params, frames: Tensor, *, beta: float, generators):
    """Plain-VAE pre-training (the per-frame ELBO with weight β), full batch of frames (n, d)
    shared or (M, n, d); ε per model and epoch from ``generators[s]``. Terms
    :data:`VAE_TERMS`, per frame."""
    net = TiedNetwork(params, gaussian=True)
    draws = Draws(generators)
    x = frames if frames.ndim == 3 else frames[None]
    n = frames.shape[-2]

    def updates():
        eps = noise(draws, (n, params["logvar_bias"].shape[-1]), frames)
        mu, logvar = net.encode(x)
        sigma = (0.5 * logvar).exp()
        z = net.decode(mu + sigma * eps)
        error = z - x
        reconstruction = (error * error).sum(dim=(1, 2)) / n
        kl = kl_to_standard_normal(mu, logvar).sum(dim=(1, 2)) / n
        grads: dict[str, Tensor] = {}
        grad_latent = net.backward_decode(error * (2.0 / n), grads)
        grad_mu = grad_latent + (beta / n) * mu
        grad_logvar = grad_latent * eps * 0.5 * sigma + (0.5 * beta / n) * (sigma * sigma - 1.0)
        net.backward_encode(grad_mu, grads, grad_logvar)
        yield torch.stack([reconstruction, kl, reconstruction + beta * kl]), grads, 1

    return updates


def vaedmp_updates(
    params, sequences: Tensor, operators, *, forcing_form, betas, lambdas, generators
):
    """VAE-DMP joint training (``models.vaedmp``): full batch of whole sequences (N, T, d)
    shared or (M, N, T, d); the decoder reads the DMP rollout of the mean plus σ ε.
    Terms :data:`VAEDMP_TERMS`, per-demonstration means."""
    net = TiedNetwork(params, "vae.", gaussian=True)
    dmp = LinearDMP(operators, forcing_form)
    n_models = len(betas)
    n_demos, n_steps, d = sequences.shape[-3:]
    x = sequences.reshape(-1, n_demos * n_steps, d)
    k = params["vae.logvar_bias"].shape[-1]
    beta = betas[:, None, None]
    lam = lambdas[:, None, None, None]
    draws = Draws(generators)

    def updates():
        eps = noise(draws, (n_demos * n_steps, k), sequences)
        mu, logvar = net.encode(x)
        rollout, residual = dmp.forward(
            mu.reshape(n_models, n_demos, n_steps, k), params["forcing_weights"]
        )
        sigma = (0.5 * logvar).exp()
        z = net.decode(rollout.reshape(mu.shape) + sigma * eps)
        error = z - x
        reconstruction = (error * error).sum(dim=(1, 2)) / n_demos
        kl = kl_to_standard_normal(mu, logvar).sum(dim=(1, 2)) / n_demos
        forcing = (residual * residual).sum(dim=(1, 2, 3)) / n_demos
        total = reconstruction + betas * kl + lambdas * forcing
        grads: dict[str, Tensor] = {}
        grad_latent = net.backward_decode(error * (2.0 / n_demos), grads)
        grad_mu, grads["forcing_weights"] = dmp.backward(
            grad_latent.reshape(rollout.shape), residual * (2.0 * lam / n_demos)
        )
        grad_mu = grad_mu.reshape(mu.shape) + beta * mu / n_demos
        grad_logvar = grad_latent * eps * 0.5 * sigma + 0.5 * beta * (sigma * sigma - 1.0) / n_demos
        net.backward_encode(grad_mu, grads, grad_logvar)
        yield torch.stack([reconstruction, kl, forcing, total]), grads, 1

    return updates


# ---------------------------------------------------------------- the loop


def optimise(
    models: Sequence[nn.Module],
    data: Tensor,
    build: Callable[[dict[str, Tensor], Tensor], Callable[[], Iterator[tuple[Tensor, dict, int]]]],
    names: Sequence[str],
    *,
    set_ndim: int,
    epochs: int,
    lr: float,
    optimizer: str = "adam",
    desc: str = "train",
    on_epoch: Callable[[int, int, dict], None] | None = None,
    dtype: torch.dtype = torch.float64,
) -> list[History]:
    """Train M models of one architecture as one batched computation: their parameters
    stacked (:func:`stack_parameters`, in ``dtype``), each epoch runs the stage's
    ``updates()`` = ``build(params, data)`` (one of the stage builders above), an
    optimiser step after each update, then one step of the cosine schedule. ``data`` is one
    training set of ``set_ndim`` axes shared by every model, or one per model (a leading
    axis M). The epoch's loss terms are the size-weighted mean over its updates;
    ``on_epoch(model_index, epoch, terms)`` at the :func:`reported` epochs.

    Returns one :class:`History` per model; the models hold their trained parameters, in
    eval mode.
    """
    if data.ndim == set_ndim + 1 and data.shape[0] != len(models):
        raise ValueError(f"{data.shape[0]} training sets for {len(models)} models")
    params = stack_parameters(models, dtype)
    order = list(params)
    # One flat buffer with every parameter a view into it: the update is a handful of
    # operations on one tensor instead of as many on each of a dozen small ones.
    flat = torch.cat([params[name].reshape(-1) for name in order])
    offset = 0
    for name in order:
        size = params[name].numel()
        params[name] = flat[offset : offset + size].view(params[name].shape)
        offset += size
    updates = build(params, data.to(dtype))
    opt = StackedOptimizer(optimizer, [flat], lr, epochs)
    rows = torch.zeros(epochs, len(names), len(models), dtype=torch.float64)
    with torch.no_grad():
        for epoch in _progress(range(epochs), desc):
            total, count = 0.0, 0
            for terms, grads, size in updates():
                opt.step([torch.cat([grads[name].reshape(-1) for name in order])])
                total = total + terms * size
                count += size
            opt.end_epoch(epoch)
            rows[epoch] = total / count
            if on_epoch and reported(epoch, epochs):
                for s, values in enumerate(rows[epoch].T.tolist()):
                    on_epoch(s, epoch, dict(zip(names, values)))
        for s, model in enumerate(models):  # slice s back into model s, in its own dtype
            for name, value in model.named_parameters():
                value.copy_(params[name][s])
            model.eval()
    return _histories(rows, names)
