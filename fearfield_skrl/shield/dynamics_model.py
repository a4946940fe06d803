"""The shield's dynamics model: one 1-H-1 ReLU MLP per env, stacked, trained in one batched loop.

The model maps an action index (a float) to the robot's relative movement as
a flat-index delta (eq. 6). All ``E`` envs' MLPs live in one parameter tensor
``(E, 3H + 1)`` laid out ``[w1 (H), b1 (H), w2 (H), b2 (1)]``, so one forward
or one training step serves every env at once.

Training is minibatch Adam on the MSE, exactly as ``torch.optim.Adam`` with
autograd would run it on each MLP alone (the tests check this to 1e-5), but
with hand-written gradients: the input takes only ``A`` values (the actions),
so a minibatch's gradient is a sum over the ``A`` actions weighted by how often
each occurs in it and by the sum of its targets. That makes a step ~25 small
tensor operations for all envs together, with no autograd graph.
"""

from __future__ import annotations

import math

import numpy as np
import torch

ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


class StackedMLP:
    """``E`` independent MLPs ``1 -> hidden -> 1`` with ReLU, as one flat parameter tensor."""

    def __init__(self, params: torch.Tensor, hidden: int, num_actions: int = 4) -> None:
        if params.dim() != 2 or params.shape[1] != 3 * hidden + 1:
            raise ValueError(f"expected parameters of shape (E, {3 * hidden + 1}), got {tuple(params.shape)}")
        self.params = params
        self.hidden = hidden
        self.num_actions = num_actions

    @classmethod
    def initialise(cls, draws: np.ndarray, hidden: int, num_actions: int = 4) -> StackedMLP:
        """Weights as ``torch.nn.Linear`` draws them: uniform in ``+-1/sqrt(fan_in)``, from ``draws``.

        ``draws`` holds ``(E, 3H + 1)`` uniforms in ``[0, 1)`` (each env's own stream).
        """
        fan_in = np.concatenate([np.ones(2 * hidden), np.full(hidden + 1, hidden)])
        bound = 1.0 / np.sqrt(fan_in)
        params = torch.as_tensor((2.0 * draws - 1.0) * bound, dtype=torch.float32)
        return cls(params.contiguous(), hidden, num_actions)

    def forward(self, actions: torch.Tensor) -> torch.Tensor:
        """Outputs ``(E, B)`` for action indices ``(E, B)`` (or ``(1, B)``, broadcast)."""
        h = self.hidden
        x = actions.to(torch.float32).unsqueeze(-1)
        hidden = torch.addcmul(self.params[:, None, h : 2 * h], x, self.params[:, None, :h]).clamp_min(0)
        return (hidden * self.params[:, None, 2 * h : 3 * h]).sum(-1) + self.params[:, 3 * h :]

    def predict_deltas(self) -> torch.Tensor:
        """Each env's predicted flat delta for every action, ``round(NN(a))`` (half to even), ``(E, A)``."""
        actions = torch.arange(self.num_actions).unsqueeze(0)
        return torch.round(self.forward(actions)).to(torch.int64)

    def as_linear_layers(self, env: int) -> torch.nn.Sequential:
        """Env ``env``'s MLP as ``Linear(1, H) -> ReLU -> Linear(H, 1)`` (a copy)."""
        h = self.hidden
        net = torch.nn.Sequential(torch.nn.Linear(1, h), torch.nn.ReLU(), torch.nn.Linear(h, 1))
        p = self.params[env]
        with torch.no_grad():
            net[0].weight.copy_(p[:h].reshape(h, 1))
            net[0].bias.copy_(p[h : 2 * h])
            net[2].weight.copy_(p[2 * h : 3 * h].reshape(1, h))
            net[2].bias.copy_(p[3 * h :])
        return net


def minibatch_order(seeds: np.ndarray, counts: torch.Tensor, epochs: int, width: int) -> torch.Tensor:
    """Each env's sample order for every epoch, ``(E, epochs, width)`` (``width`` = samples held).

    Env ``e``'s first ``counts[e]`` positions are a fresh uniform permutation of
    its samples each epoch (``torch.randperm`` from a generator seeded by
    ``seeds[e]`` alone, so batching cannot change it); the rest is padding.
    """
    order = torch.arange(width).repeat(len(seeds), epochs, 1)
    generator = torch.Generator()
    for env, (seed, count) in enumerate(zip(seeds.tolist(), counts.tolist(), strict=True)):
        generator.manual_seed(int(seed) & 0x7FFF_FFFF_FFFF_FFFF)
        for epoch in range(epochs):
            order[env, epoch, :count] = torch.randperm(count, generator=generator)
    return order


def train_stacked(
    model: StackedMLP,
    actions: torch.Tensor,
    targets: torch.Tensor,
    counts: torch.Tensor,
    order: torch.Tensor,
    train: torch.Tensor,
    batch_size: int,
    learning_rate: float,
) -> None:
    """Train, in place, the MLPs of the envs where ``train`` is True; the others stay exactly as they are.

    Env ``e`` uses its first ``counts[e]`` samples of ``actions``/``targets``
    ``(E, N)``, in the per-epoch order ``order`` ``(E, epochs, N)`` (see
    :func:`minibatch_order`), in minibatches of ``batch_size``, the last
    partial batch kept; loss MSE; a fresh Adam state (torch's defaults but
    ``learning_rate``) for this call.
    """
    num_envs, n = actions.shape
    epochs = order.shape[1]
    steps_per_epoch = math.ceil(n / batch_size)
    width = steps_per_epoch * batch_size
    beta1, beta2 = ADAM_BETAS
    h, num_actions = model.hidden, model.num_actions

    # Each minibatch as per-action counts and target sums, (steps, E, A), steps = epochs * steps_per_epoch.
    valid = (torch.arange(width) < counts[:, None]).unsqueeze(1)
    pad = (0, width - n)
    order = torch.nn.functional.pad(order, pad)
    shape = (num_envs, epochs * steps_per_epoch, batch_size)
    batch_actions = torch.gather(actions.unsqueeze(1).expand(-1, epochs, -1), 2, order.clamp_max(n - 1))
    batch_targets = torch.gather(targets.unsqueeze(1).expand(-1, epochs, -1), 2, order.clamp_max(n - 1))
    in_batch = valid.expand(-1, epochs, -1).to(torch.float32).reshape(shape)
    batch_actions = batch_actions.reshape(shape)
    action_counts = torch.zeros(*shape[:2], num_actions).scatter_add_(2, batch_actions, in_batch)
    target_sums = torch.zeros(*shape[:2], num_actions).scatter_add_(
        2, batch_actions, batch_targets.reshape(shape) * in_batch
    )
    batch_sizes = action_counts.sum(-1)
    active = (batch_sizes > 0) & train[:, None]

    # d(MSE)/d(output of action a) = (2 / B) * (count_a * output_a - target_sum_a)
    scale = torch.where(active, 2.0 / batch_sizes.clamp_min(1), 0.0).unsqueeze(-1)
    count_weight = (action_counts * scale).transpose(0, 1).unsqueeze(-1).contiguous()
    target_weight = (-target_sums * scale).transpose(0, 1).unsqueeze(-1).contiguous()

    # Adam's per-env bias corrections, from each env's own count of steps taken.
    adam_steps = active.to(torch.float64).cumsum(1)
    step_sizes = torch.where(active, -learning_rate / (1 - beta1**adam_steps), 0.0)
    inverse_corrections = torch.where(active, 1 / torch.sqrt(1 - beta2**adam_steps), 1.0)
    step_sizes = step_sizes.to(torch.float32).T.unsqueeze(-1).contiguous()  # (steps, E, 1)
    inverse_corrections = inverse_corrections.to(torch.float32).T.unsqueeze(-1).contiguous()
    moment_rates = torch.stack(((1 - beta1) * active, (1 - beta2) * active)).to(torch.float32)
    moment_rates = moment_rates.permute(2, 0, 1).unsqueeze(-1).contiguous()  # (steps, 2, E, 1)

    params = model.params
    w1, b1 = params[:, None, :h], params[:, None, h : 2 * h]
    w2_row, w2_column, b2 = params[:, None, 2 * h : 3 * h], params[:, 2 * h : 3 * h, None], params[:, None, 3 * h :]
    x = torch.arange(num_actions, dtype=torch.float32).reshape(1, -1, 1)
    eps = torch.tensor(ADAM_EPS)
    moments = torch.zeros(2, *params.shape)  # Adam's first and second moments, updated by one lerp_
    moment1, moment2 = moments[0], moments[1]
    # Preallocated buffers: the loop allocates nothing. Each action's gradient terms are written
    # straight into their slots of `per_action` ([w1, b1, w2, b2]) and summed over actions.
    hidden, scratch_hidden = torch.empty(num_envs, num_actions, h), torch.empty(num_envs, num_actions, h)
    output = torch.empty(num_envs, num_actions, 1)
    per_action = torch.empty(num_envs, num_actions, 3 * h + 1)
    grad_w1, d_hidden = per_action[..., :h], per_action[..., h : 2 * h]
    grad_w2, residual = per_action[..., 2 * h : 3 * h], per_action[..., 3 * h :]
    grads = torch.empty_like(moments)  # [grad, grad * grad]
    grad, grad_squared = grads[0], grads[1]
    scratch, denom = torch.empty_like(params), torch.empty_like(params)
    threshold_backward = torch.ops.aten.threshold_backward.grad_input
    for step in range(count_weight.shape[0]):
        # forward for the A actions, then d(loss)/d(output) per action
        torch.addcmul(b1, x, w1, out=hidden)
        hidden.clamp_min_(0)
        torch.baddbmm(b2, hidden, w2_column, out=output)
        torch.addcmul(target_weight[step], count_weight[step], output, out=residual)
        # backward
        torch.mul(residual, w2_row, out=scratch_hidden)
        threshold_backward(scratch_hidden, hidden, 0, grad_input=d_hidden)
        torch.mul(d_hidden, x, out=grad_w1)
        torch.mul(hidden, residual, out=grad_w2)
        torch.sum(per_action, 1, out=grad)
        # Adam (masked: an env whose batch is empty at this step has zero rates and step size)
        torch.mul(grad, grad, out=grad_squared)
        moments.lerp_(grads, moment_rates[step])
        torch.sqrt(moment2, out=denom)
        torch.addcmul(eps, denom, inverse_corrections[step], out=denom)
        torch.div(moment1, denom, out=scratch)
        params.addcmul_(scratch, step_sizes[step])
