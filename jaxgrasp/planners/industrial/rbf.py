"""Radial basis function networks that judge grasps (seed 003, sections 5-6.1, Fig. 5, Fig. 7).

One network per gripper class: a hidden layer of Gaussian neurons and a linear output layer
with five neurons, one per linguistic judgement (``LABELS``: optimum, good, quite good,
acceptable, bad). Two adjacent active outputs give the intermediate judgement (e.g.
"good-optimum"), so the network answers on nine levels (``JUDGEMENTS``, 0 = bad .. 8 =
optimum).

Hidden neuron i (the paper's transfer function, MATLAB ``radbas``): with ``spread`` the
distance at which the neuron's output is 0.5,
``h_i(p) = exp(-ln 2 * |p - w_i|^2 / spread_i^2)`` where ``w_i`` is the parameter vector of the
example that gave the largest error when the neuron was added.

Training, as the paper (and MATLAB's ``newrb``): start with no hidden neuron; repeatedly add
one neuron centred on the training example with the largest sum-squared output error and
solve the output layer by least squares, until the sum-squared error over the training set
falls below ``error_goal`` or ``max_neurons`` is reached (:func:`grow_network`). Examples
with the same inputs as a centre are never centres again (the families repeat inputs: 320
magnetic examples hold 171 distinct vectors, and a copied neuron only made the least
squares singular). Around it
runs the iterative training/validation procedure of Fig. 7 (:func:`train_network`): a first
training set TS1 trains the network; the examples of the validation set VS1 that the network
judges wrongly join TS1 to make TS2; the ones judged correctly, with new examples, make
VS2; repeat until (almost) no validation error. Finally the centres, widths and weights are
refined with optax (adam, a fixed number of steps) on the final training set; the refined
network is kept only if it judges no more examples of the pool wrongly than the grown one
(validated as Fig. 7 validates every network).

Networks are :class:`RBFParams` pytrees with a fixed maximum neuron count and an ``active``
mask, so shapes are static under jit; the forward pass is pure, jitted and vmapped over
grasps. :func:`save_network` / :func:`load_network` write and read ``.npz`` files
atomically with a format version.
"""

from __future__ import annotations

import dataclasses
import json
import math
from functools import partial
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp.io import atomic_write_bytes, npz_bytes

__all__ = [
    "FORMAT_VERSION",
    "JUDGEMENTS",
    "LABELS",
    "NUM_OUTPUTS",
    "RBFParams",
    "TrainConfig",
    "TrainReport",
    "decode",
    "grow_network",
    "init_params",
    "judgement_level",
    "label_targets",
    "load_network",
    "predict",
    "rbf_forward",
    "refine_network",
    "save_network",
    "sum_squared_error",
    "train_network",
]

FORMAT_VERSION = 1
LABELS = ("optimum", "good", "quite_good", "acceptable", "bad")
NUM_OUTPUTS = len(LABELS)
# Level 2 * (4 - k) is output k alone; odd levels are two adjacent outputs.
JUDGEMENTS = ("bad", "bad-acceptable", "acceptable", "acceptable-quite_good", "quite_good",
              "quite_good-good", "good", "good-optimum", "optimum")
_LN2 = math.log(2.0)


class RBFParams(NamedTuple):
    """An RBF network with at most M hidden neurons on D inputs.

    Fields:
      centres: float32 [M, D], the paper's w_i.
      log_spread: float32 [M], log of each neuron's spread (output 0.5 at that distance).
      weights: float32 [M, 5], output layer.
      bias: float32 [5], output layer bias.
      active: bool [M], which neurons exist (inactive ones contribute nothing).
    """

    centres: jax.Array
    log_spread: jax.Array
    weights: jax.Array
    bias: jax.Array
    active: jax.Array

    @property
    def num_neurons(self) -> int:
        """Active hidden neurons (host value)."""
        return int(np.sum(np.asarray(self.active)))


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Training of one network (static under jit).

    Attributes:
      max_neurons: the paper's "maximum number of neurons in the hidden layer" (Table 5:
        250 two-jaw, 150 magnetic and vacuum); also the static M of :class:`RBFParams`.
      error_goal: the paper's "maximum sum-squared error" (Table 5: 4.0 two-jaw, 1.0
        magnetic and vacuum).
      spread: initial spread of the Gaussian neurons (not given by the paper).
      ridge: Tikhonov term on the hidden-to-output weights, relative to the mean diagonal of
        the Gram matrix (not in the paper; keeps the least squares well posed when neurons
        are nearly collinear and the error goal is out of reach with noisy labels).
      initial_train_fraction: size of TS1 as a fraction of the training pool (Fig. 7).
      validation_fraction: size of each validation set VS_i as a fraction of the pool.
      max_rounds: bound on Fig. 7's iterations.
      max_validation_errors: stop Fig. 7 when a validation set has at most this many errors.
      refine_steps: optax adam steps after growing (0: no refinement).
      learning_rate: adam's step size.
      tolerance_levels: in Fig. 7's validation a judgement is "correct" when within this
        many of the 9 levels of the label (0: only the exact judgement; the paper moves
        every example with an "unexpected output" to the training set).
    """

    max_neurons: int = 250
    error_goal: float = 4.0
    spread: float = 0.3
    ridge: float = 1e-6
    initial_train_fraction: float = 0.4
    validation_fraction: float = 0.15
    max_rounds: int = 8
    max_validation_errors: int = 0
    refine_steps: int = 200
    learning_rate: float = 3e-3
    tolerance_levels: int = 0

    def __post_init__(self):
        if self.max_neurons < 1:
            raise ValueError(f"TrainConfig.max_neurons must be >= 1, got {self.max_neurons}")
        if not (self.error_goal >= 0):
            raise ValueError(f"TrainConfig.error_goal must be >= 0, got {self.error_goal}")
        if not (self.spread > 0):
            raise ValueError(f"TrainConfig.spread must be > 0, got {self.spread}")
        for name in ("initial_train_fraction", "validation_fraction"):
            value = getattr(self, name)
            if not (0 < value <= 1):
                raise ValueError(f"TrainConfig.{name} must be in (0, 1], got {value}")


@dataclasses.dataclass(frozen=True)
class TrainReport:
    """What training did (host values).

    Attributes:
      training_set_size: examples in the final training set.
      neurons: hidden neurons at the end of growing.
      sse: sum-squared error over the final training set after growing.
      sse_refined: the same after the optax refinement.
      goal_reached: whether growing stopped on the error goal (not on the neuron limit).
      rounds: Fig. 7 iterations.
      validation_errors: wrong judgements in each round's validation set.
      validation_sizes: size of each round's validation set.
      refined_kept: whether the optax refinement was kept (it must judge no more examples
        of the pool wrongly than the grown network; else the grown network is returned).
    """

    training_set_size: int
    neurons: int
    sse: float
    sse_refined: float
    goal_reached: bool
    rounds: int
    validation_errors: tuple[int, ...]
    validation_sizes: tuple[int, ...]
    refined_kept: bool = False


def init_params(num_inputs: int, max_neurons: int, *, spread: float = 0.5) -> RBFParams:
    """A network with no active neuron (outputs = bias = 0)."""
    return RBFParams(
        centres=jnp.zeros((max_neurons, num_inputs), jnp.float32),
        log_spread=jnp.full((max_neurons,), math.log(spread), jnp.float32),
        weights=jnp.zeros((max_neurons, NUM_OUTPUTS), jnp.float32),
        bias=jnp.zeros((NUM_OUTPUTS,), jnp.float32),
        active=jnp.zeros((max_neurons,), bool),
    )


def _hidden(params: RBFParams, x: jax.Array) -> jax.Array:
    """Hidden-layer outputs [M] for one input [D]."""
    diff = params.centres - x[None, :]
    d2 = jnp.sum(diff * diff, -1)
    inv_s2 = jnp.exp(-2.0 * params.log_spread)
    return jnp.where(params.active, jnp.exp(-_LN2 * d2 * inv_s2), 0.0)


def rbf_forward(params: RBFParams, x: jax.Array) -> jax.Array:
    """The network's five outputs for one parameter vector.

    Args:
      params: the network.
      x: float32 ``[D]`` grasp parameters.
    Returns:
      float32 ``[5]`` outputs in ``LABELS`` order (optimum .. bad).
    """
    return _hidden(params, x) @ params.weights + params.bias


def decode(outputs: jax.Array, *, threshold: float = 0.5) -> jax.Array:
    """Judgement level 0 (bad) .. 8 (optimum) from the five outputs of one grasp.

    The strongest output k gives level 2 (4 - k); when its stronger neighbour j is also
    active (>= ``threshold``) the answer is the intermediate level between k and j.

    Args:
      outputs: ``[5]`` network outputs.
    Returns:
      int32 scalar level (index into ``JUDGEMENTS``).
    """
    k = jnp.argmax(outputs)
    left = jnp.where(k > 0, outputs[jnp.maximum(k - 1, 0)], -jnp.inf)
    right = jnp.where(k < NUM_OUTPUTS - 1, outputs[jnp.minimum(k + 1, NUM_OUTPUTS - 1)],
                      -jnp.inf)
    j = jnp.where(left >= right, k - 1, k + 1)
    neighbour = jnp.maximum(left, right)
    level_k = 2 * (NUM_OUTPUTS - 1 - k)
    level_j = 2 * (NUM_OUTPUTS - 1 - j)
    both = (neighbour >= threshold) & (outputs[k] >= threshold)
    return jnp.where(both, (level_k + level_j) // 2, level_k).astype(jnp.int32)


def _quality(outputs: jax.Array) -> jax.Array:
    """Expected quality in [0, 1] from the positive outputs (a tie-break within a level)."""
    pos = jnp.maximum(outputs, 0.0)
    values = jnp.linspace(1.0, 0.0, NUM_OUTPUTS)
    total = jnp.sum(pos)
    return jnp.where(total > 1e-9, jnp.sum(pos * values) / jnp.where(total > 1e-9, total, 1.0),
                     0.0)


@jax.jit
def predict(params: RBFParams, x: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Outputs, levels and scores of a batch of grasps (jitted, vmapped).

    Args:
      params: the network.
      x: float32 ``[N, D]``.
    Returns:
      ``(outputs [N, 5], level int32 [N], score [N])`` with score = level / 8 + 0.01 times
      the expected quality (a tie-break within a level).
    """
    outputs = jax.vmap(rbf_forward, in_axes=(None, 0))(params, x)
    level = jax.vmap(decode)(outputs)
    score = level.astype(jnp.float32) / 8.0 + 0.01 * jax.vmap(_quality)(outputs)
    return outputs, level, score


def judgement_level(label: str) -> int:
    """Level 0..8 of a judgement name (``LABELS`` or ``JUDGEMENTS``, '-' or '_' joined)."""
    name = label.strip().lower().replace(" ", "_")
    if name in LABELS:
        return 2 * (NUM_OUTPUTS - 1 - LABELS.index(name))
    for i, j in enumerate(JUDGEMENTS):
        a = j.split("-")
        if name in (j, "-".join(reversed(a)), "_".join(a), "_".join(reversed(a))):
            return i
    raise ValueError(f"label: unknown judgement {label!r}; known: {LABELS} and the "
                     f"intermediate {JUDGEMENTS[1::2]}")


def label_targets(levels) -> np.ndarray:
    """One-hot targets ``[N, 5]``; an intermediate level sets both adjacent outputs to 1."""
    levels = np.asarray(levels, dtype=np.int64)
    if levels.ndim != 1 or np.any((levels < 0) | (levels > 8)):
        raise ValueError(f"levels must be a 1-D array of ints in 0..8, got {levels!r}")
    out = np.zeros((len(levels), NUM_OUTPUTS), np.float32)
    hi = (NUM_OUTPUTS - 1) - levels // 2
    out[np.arange(len(levels)), hi] = 1.0
    odd = levels % 2 == 1
    out[np.flatnonzero(odd), hi[odd] - 1] = 1.0
    return out


def sum_squared_error(params: RBFParams, x: jax.Array, targets: jax.Array, *,
                      mask: jax.Array | None = None) -> jax.Array:
    """Sum over examples (and outputs) of the squared output error."""
    y = jax.vmap(rbf_forward, in_axes=(None, 0))(params, x)
    err = jnp.sum((targets - y) ** 2, -1)
    if mask is not None:
        err = jnp.where(mask, err, 0.0)
    return jnp.sum(err)


def _solve_output(params: RBFParams, x, targets, mask, ridge) -> RBFParams:
    """Least-squares output layer (weights and bias) for the active neurons."""
    h = jax.vmap(_hidden, in_axes=(None, 0))(params, x)
    phi = jnp.concatenate([h, jnp.ones((x.shape[0], 1), h.dtype)], axis=1)
    phi = jnp.where(mask[:, None], phi, 0.0)
    col_on = jnp.concatenate([params.active, jnp.ones((1,), bool)])
    gram = phi.T @ phi
    scale = jnp.maximum(jnp.mean(jnp.diag(gram)), 1e-6)
    # Ridge on the hidden weights only: far from every centre the output tends to the bias,
    # which the least squares then sets near the mean target (the prior), not to a large
    # value that cancels near-collinear neurons.
    penalty = jnp.where(params.active, ridge * scale, 1.0)
    gram = gram + jnp.diag(jnp.concatenate([penalty, jnp.full((1,), 1e-9 * scale)]))
    sol = jnp.linalg.solve(gram, phi.T @ jnp.where(mask[:, None], targets, 0.0))
    sol = jnp.where(col_on[:, None], sol, 0.0)
    return params._replace(weights=sol[:-1], bias=sol[-1])


def _grow(x, targets, mask, spread, error_goal, ridge, *, max_neurons):
    """newrb-style growing on the host in float64 (returns params, neuron count, SSE).

    The least squares of the output layer is the one of :func:`_solve_output` (ridge on the
    hidden weights, relative to the mean diagonal of the ``max_neurons + 1`` Gram matrix),
    solved in float64 with the Gram matrix kept up to date one column at a time. Why not
    float32 under jit, as before: the normal equations square the design matrix's condition
    number, and at the wide spreads the paper's MATLAB (``newrb``, default spread 1, double
    precision) uses, the float32 solve lost the fit: on an inner split of the magnetic
    rubric examples (dev seed 1) the training SSE after growing was 34.9 at spread 0.6 and
    455 at spread 1.0 (held-out exact 0.76, 0.50), against 8.1 and 15.4 (0.96, 0.94) for the
    same problem solved by QR. The spread selection could then only pick narrow spreads,
    which interpolate worse between the examples.
    """
    rows = np.flatnonzero(mask)
    xs = np.asarray(x, np.float64)[rows]
    t = np.asarray(targets, np.float64)[rows]
    n = len(rows)
    d2 = np.sum((xs[:, None, :] - xs[None, :, :]) ** 2, -1)
    h_all = np.exp(-_LN2 * d2 / float(spread) ** 2)        # [n, n]: candidate j's column
    cols = []                                              # chosen candidates (into rows)
    used = np.zeros(n, bool)
    gram = np.array([[float(n)]])                          # [phi^T phi] with phi = [h, 1]
    rhs = t.sum(0, keepdims=True)                          # phi^T t
    diag_h = 0.0                                           # sum of the hidden columns' norms

    def solve(gram, rhs, diag_h):
        scale = max((diag_h + n) / (max_neurons + 1), 1e-6)
        pen = np.concatenate([np.full(len(gram) - 1, float(ridge) * scale), [1e-9 * scale]])
        return np.linalg.solve(gram + np.diag(pen), rhs)

    def sse_of(sol):
        phi = np.concatenate([h_all[:, cols], np.ones((n, 1))], 1)
        y = phi @ sol
        return y, float(np.sum((t - y) ** 2))

    sol = solve(gram, rhs, diag_h)
    y, sse = sse_of(sol)
    while len(cols) < max_neurons and sse > float(error_goal) and not used.all():
        err = np.where(used, -1.0, np.sum((t - y) ** 2, -1))
        idx = int(np.argmax(err))
        h = h_all[:, idx]
        phi = np.concatenate([h_all[:, cols], np.ones((n, 1))], 1)
        cross = phi.T @ h
        m = len(gram)
        # keep the bias last: [hidden..., new, bias]
        order = list(range(m - 1)) + [m, m - 1]
        g_ext = np.zeros((m + 1, m + 1))
        g_ext[:m, :m] = gram
        g_ext[:m, m] = cross
        g_ext[m, :m] = cross
        g_ext[m, m] = h @ h
        g_new = g_ext[np.ix_(order, order)]
        rhs_new = np.concatenate([rhs, (h @ t)[None]], 0)[order]
        try:
            sol_new = solve(g_new, rhs_new, diag_h + h @ h)
        except np.linalg.LinAlgError:
            break
        cols_new = cols + [idx]
        cols, gram, rhs, diag_h = cols_new, g_new, rhs_new, diag_h + h @ h
        y_new, sse_new = sse_of(sol_new)
        if not np.isfinite(sse_new):  # an ill-conditioned solve: keep the last network, stop
            cols = cols[:-1]
            break
        sol, y, sse = sol_new, y_new, sse_new
        # examples with the same inputs as the new centre cannot be centres any more: a
        # second neuron there would be a copy of the first (a singular least squares)
        used |= np.all(xs == xs[idx][None, :], axis=-1)
    k = len(cols)
    d = xs.shape[1]
    centres = np.zeros((max_neurons, d), np.float32)
    centres[:k] = xs[cols]
    weights = np.zeros((max_neurons, NUM_OUTPUTS), np.float32)
    weights[:k] = sol[:k]
    active = np.zeros(max_neurons, bool)
    active[:k] = True
    params = RBFParams(
        centres=jnp.asarray(centres),
        log_spread=jnp.full((max_neurons,), math.log(float(spread)), jnp.float32),
        weights=jnp.asarray(weights), bias=jnp.asarray(sol[k], jnp.float32),
        active=jnp.asarray(active))
    return params, k, sse


def grow_network(x, targets, *, config: TrainConfig, mask=None) -> tuple[RBFParams, float]:
    """Adds neurons one at a time at the worst example until SSE < goal or the limit.

    Args:
      x: float32 ``[N, D]`` training parameters.
      targets: float32 ``[N, 5]`` (:func:`label_targets`).
      config: ``max_neurons``, ``error_goal``, ``spread``, ``ridge``.
      mask: optional bool ``[N]``; False rows are padding.
    Returns:
      ``(params, sse)`` with ``params`` holding ``config.max_neurons`` slots.
    """
    x = jnp.asarray(x, jnp.float32)
    targets = jnp.asarray(targets, jnp.float32)
    if x.ndim != 2 or targets.shape != (x.shape[0], NUM_OUTPUTS):
        raise ValueError(f"x must be [N, D] and targets [N, {NUM_OUTPUTS}], got {x.shape} "
                         f"and {targets.shape}")
    mask = jnp.ones((x.shape[0],), bool) if mask is None else jnp.asarray(mask, bool)
    params, _, sse = _grow(np.asarray(x), np.asarray(targets), np.asarray(mask),
                           config.spread, config.error_goal, config.ridge,
                           max_neurons=config.max_neurons)
    return params, float(sse)


@partial(jax.jit, static_argnames=("steps", "learning_rate"))
def _refine(params, x, targets, mask, *, steps, learning_rate):
    """Adam on (centres, log_spread, weights, bias) for a fixed number of steps."""
    optimizer = optax.adam(learning_rate)
    trainable = (params.centres, params.log_spread, params.weights, params.bias)

    def loss(tr):
        p = params._replace(centres=tr[0], log_spread=tr[1], weights=tr[2], bias=tr[3])
        return sum_squared_error(p, x, targets, mask=mask)

    def step(carry, _):
        tr, opt_state = carry
        value, grads = jax.value_and_grad(loss)(tr)
        updates, opt_state = optimizer.update(grads, opt_state, tr)
        return (optax.apply_updates(tr, updates), opt_state), value

    (trainable, _), _ = jax.lax.scan(step, (trainable, optimizer.init(trainable)), None,
                                     length=steps)
    out = params._replace(centres=trainable[0], log_spread=trainable[1],
                          weights=trainable[2], bias=trainable[3])
    return out, loss(trainable)


def refine_network(params: RBFParams, x, targets, *, steps: int, learning_rate: float,
                   mask=None) -> tuple[RBFParams, float]:
    """Refines centres, widths and weights with optax adam (fixed step count).

    Refinement is kept only if it lowers the training SSE (it always starts from ``params``).

    Returns:
      ``(params, sse)`` after refinement.
    """
    x = jnp.asarray(x, jnp.float32)
    targets = jnp.asarray(targets, jnp.float32)
    mask = jnp.ones((x.shape[0],), bool) if mask is None else jnp.asarray(mask, bool)
    before = float(sum_squared_error(params, x, targets, mask=mask))
    if steps <= 0:
        return params, before
    refined, after = _refine(params, x, targets, mask, steps=int(steps),
                             learning_rate=float(learning_rate))
    after = float(after)
    if not np.isfinite(after) or after > before:
        return params, before
    return refined, after


def train_network(key: jax.Array, x, levels, *, config: TrainConfig = TrainConfig()
                  ) -> tuple[RBFParams, TrainReport]:
    """Fig. 7's training/validation procedure, newrb growing, then optax refinement.

    Args:
      key: PRNG key (the order in which the pool's examples are used).
      x: float32 ``[N, D]`` parameters of the training pool.
      levels: int ``[N]`` judgement levels 0..8 (:func:`judgement_level`).
      config: the training configuration.
    Returns:
      ``(params, report)``.
    """
    x = np.asarray(x, np.float32)
    levels = np.asarray(levels, np.int64)
    if x.ndim != 2 or levels.shape != (x.shape[0],):
        raise ValueError(f"x must be [N, D] and levels [N], got {x.shape} and {levels.shape}")
    n = len(x)
    if n < 2:
        raise ValueError(f"train_network needs at least 2 examples, got {n}")
    targets = label_targets(levels)
    order = np.asarray(jax.random.permutation(key, n))
    n_train = max(1, int(round(config.initial_train_fraction * n)))
    n_val = max(1, int(round(config.validation_fraction * n)))
    train_idx = list(order[:n_train])
    queue = list(order[n_train:])
    val_idx, queue = queue[:n_val], queue[n_val:]
    errors, sizes = [], []
    rounds = 0
    while True:
        mask = np.zeros(n, bool)
        mask[train_idx] = True
        params, sse = grow_network(x, targets, config=config, mask=mask)
        rounds += 1
        if not val_idx:
            break
        _, pred, _ = predict(params, jnp.asarray(x[val_idx]))
        wrong_mask = np.abs(np.asarray(pred) - levels[val_idx]) > config.tolerance_levels
        wrong = [i for i, w in zip(val_idx, wrong_mask) if w]
        right = [i for i, w in zip(val_idx, wrong_mask) if not w]
        errors.append(len(wrong))
        sizes.append(len(val_idx))
        if len(wrong) <= config.max_validation_errors or rounds >= config.max_rounds:
            if wrong and rounds >= config.max_rounds:
                # Last round: the wrong examples still join the training set.
                train_idx += wrong
                mask[train_idx] = True
                params, sse = grow_network(x, targets, config=config, mask=mask)
            break
        train_idx += wrong
        fresh, queue = queue[:n_val], queue[n_val:]
        val_idx = right + fresh
    neurons = params.num_neurons
    refined, sse_refined = refine_network(params, x, targets, steps=config.refine_steps,
                                          learning_rate=config.learning_rate,
                                          mask=jnp.asarray(mask))
    # Fig. 7 validates every network it keeps; the refinement (ours, not the paper's) fits
    # the final training set only, so it is validated too: on the whole pool (the training
    # set and every example Fig. 7 has judged correct), kept only if it judges no more of
    # them wrongly than the grown network. Why: on the magnetic examples (dev seed 1) 200
    # adam steps halved the training SSE (0.88 -> 0.43) and lost held-out exactness (0.81 ->
    # 0.80; 1000 steps: 0.77).
    kept = refined is not params
    if kept:
        xs = jnp.asarray(x)
        wrong_grown = int(np.sum(np.asarray(predict(params, xs)[1]) != levels))
        wrong_refined = int(np.sum(np.asarray(predict(refined, xs)[1]) != levels))
        kept = wrong_refined <= wrong_grown
        if not kept:
            refined, sse_refined = params, sse
    report = TrainReport(
        training_set_size=int(mask.sum()), neurons=neurons, sse=sse,
        sse_refined=sse_refined, goal_reached=sse <= config.error_goal, rounds=rounds,
        validation_errors=tuple(errors), validation_sizes=tuple(sizes), refined_kept=kept)
    return refined, report


# --------------------------------------------------------------------------- persistence

def save_network(path: str | Path, params: RBFParams, *, gripper: str,
                 metadata: dict | None = None) -> Path:
    """Writes a network to ``path`` (.npz) atomically, with ``FORMAT_VERSION`` (same bytes for
    the same network and metadata: :func:`jaxgrasp.io.npz_bytes`).

    Args:
      path: destination file.
      params: the network.
      gripper: its gripper class.
      metadata: JSON-serialisable extras (training report, configuration).
    Returns:
      The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = {"format_version": FORMAT_VERSION, "gripper": gripper,
              "metadata": metadata or {}}
    arrays = {name: np.asarray(value) for name, value in params._asdict().items()}
    header_bytes = np.frombuffer(json.dumps(header).encode(), np.uint8)
    return atomic_write_bytes(path, npz_bytes({"header": header_bytes, **arrays}))


def load_network(path: str | Path) -> tuple[RBFParams, str, dict]:
    """Reads a network written by :func:`save_network`.

    Returns:
      ``(params, gripper, metadata)``.
    Raises:
      FileNotFoundError: no such file.
      ValueError: not a network file, or another format version.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"network: no such file {str(path)!r}")
    try:
        with np.load(path) as data:
            header = json.loads(bytes(data["header"]).decode())
            arrays = {name: data[name] for name in RBFParams._fields}
    except (KeyError, ValueError, OSError) as e:
        raise ValueError(f"network: {str(path)!r} is not a jaxgrasp RBF network file: {e}") from e
    if header.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"network: {str(path)!r} has format version "
                         f"{header.get('format_version')!r}, expected {FORMAT_VERSION}")
    params = RBFParams(
        centres=jnp.asarray(arrays["centres"], jnp.float32),
        log_spread=jnp.asarray(arrays["log_spread"], jnp.float32),
        weights=jnp.asarray(arrays["weights"], jnp.float32),
        bias=jnp.asarray(arrays["bias"], jnp.float32),
        active=jnp.asarray(arrays["active"], bool),
    )
    return params, header["gripper"], header.get("metadata", {})
