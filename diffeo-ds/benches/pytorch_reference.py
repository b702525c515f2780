"""The PyTorch + torchdiffeq side of issue 12's comparison: the same computations as the
criterion bench `ds` (benches/ds.rs), timed with medians over repeated calls.

d = 2, v(t, x) = N([x, t]) an MLP 3 x 64 tanh (or the ResNet 10 x 512 of the paper's LASA
network), RK4 (torchdiffeq's `rk4`, Kutta's 3/8 rule) x 10 steps each way, latent
f0(y) = -(y - y*), y* = phi_1^{-1}(x*), x* = 0, f(x) = J_1(y) f0(y) with J_1(y) the inverse of
the Jacobian of the backward map at x (the `backward-jacobian` mode).

Each figure is tried in every variant PyTorch offers here (reverse-mode Jacobians with
`torch.autograd.grad`, forward-mode `torch.func.jacfwd`, f64 and f32) and each variant's median
is printed, so the best can be quoted.

    pip install torch torchdiffeq
    python diffeo-ds/benches/pytorch_reference.py --threads 2
"""

import argparse
import statistics
import time

import torch
import torchdiffeq


def mlp(width=64, hidden=3):
    layers, fan_in = [], 3
    for _ in range(hidden):
        layers += [torch.nn.Linear(fan_in, width), torch.nn.Tanh()]
        fan_in = width
    layers.append(torch.nn.Linear(fan_in, 2))
    return torch.nn.Sequential(*layers)


class ResNet(torch.nn.Module):
    """Dense 3 -> w, `blocks` residual blocks h += tanh(W h + b), dense w -> 2."""

    def __init__(self, blocks=10, width=512):
        super().__init__()
        self.inp = torch.nn.Linear(3, width)
        self.blocks = torch.nn.ModuleList(
            torch.nn.Linear(width, width) for _ in range(blocks)
        )
        self.out = torch.nn.Linear(width, 2)

    def forward(self, z):
        h = self.inp(z)
        for b in self.blocks:
            h = h + torch.tanh(b(h))
        return self.out(h)


class Field(torch.nn.Module):
    """v(t, x) = N([x, t]); called by odeint with the backward time running 1 -> 0."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, t, x):
        tt = t.expand(x.shape[:-1] + (1,))
        return self.net(torch.cat([x, tt], dim=-1))


def backward_map(field, x):
    """y = phi_1^{-1}(x): the flow integrated from t = 1 to t = 0."""
    ts = torch.tensor([1.0, 0.0], dtype=x.dtype)
    return torchdiffeq.odeint(field, x, ts, method="rk4", options={"step_size": 0.1})[-1]


def velocity_autograd(field, x, ystar, create_graph=False):
    """f(x) for a batch: per-point Jacobians of the backward map by two reverse sweeps."""
    if not x.requires_grad:
        x = x.clone().requires_grad_(True)
    y = backward_map(field, x)
    rows = [
        torch.autograd.grad(y[:, i].sum(), x, create_graph=create_graph, retain_graph=True)[0]
        for i in range(2)
    ]
    jb = torch.stack(rows, dim=1)  # B x 2 x 2, d y / d x
    f0 = -(y - ystar)
    return torch.linalg.solve(jb, f0.unsqueeze(-1)).squeeze(-1)


def velocity_jacfwd(field, x, ystar):
    """f(x) for one point: the Jacobian of the backward map by forward mode."""
    back = lambda p: backward_map(field, p.unsqueeze(0)).squeeze(0)  # noqa: E731
    jb = torch.func.jacfwd(back)(x[0])
    y = back(x[0])
    return torch.linalg.solve(jb, -(y - ystar[0])).unsqueeze(0)


def median_seconds(fn, min_time=2.0, min_reps=5, max_reps=2000):
    fn()  # warm-up
    times, start = [], time.perf_counter()
    while len(times) < min_reps or (time.perf_counter() - start < min_time and len(times) < max_reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def report(name, seconds):
    unit, scale = ("ms", 1e3) if seconds >= 1e-3 else ("µs", 1e6)
    print(f"{name:<58} {seconds * scale:10.2f} {unit}", flush=True)


def points(n, dtype):
    i = torch.arange(2 * n, dtype=torch.float64)
    return (0.5 * torch.sin(i * 0.731)).reshape(n, 2).to(dtype)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--min-time", type=float, default=2.0, help="seconds per figure")
    ap.add_argument("--skip-resnet", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, torchdiffeq {torchdiffeq.__version__}, {args.threads} thread(s)")
    for dtype in (torch.float64, torch.float32):
        tag = "f64" if dtype == torch.float64 else "f32"
        field = Field(mlp()).to(dtype)
        xstar = torch.zeros(1, 2, dtype=dtype)
        with torch.no_grad():
            ystar = backward_map(field, xstar)
        one = torch.tensor([[0.3, -0.2]], dtype=dtype)
        batch = points(1000, dtype)
        train_x = points(700, dtype)
        train_v = -train_x
        t = lambda f: median_seconds(f, args.min_time)  # noqa: E731
        report(f"f(x) single query, autograd [{tag}]", t(lambda: velocity_autograd(field, one, ystar)))
        report(f"f(x) single query, jacfwd [{tag}]", t(lambda: velocity_jacfwd(field, one, ystar)))
        report(f"f(x) batch of 1000, autograd [{tag}]", t(lambda: velocity_autograd(field, batch, ystar)))

        def step():
            field.zero_grad()
            ys = backward_map(field, xstar)  # y* moves with the parameters
            f = velocity_autograd(field, train_x, ys, create_graph=True)
            loss = ((f - train_v) ** 2).sum(dim=1).mean()
            loss.backward()
            return loss

        report(f"loss and gradient, 700 points [{tag}]", t(step))
        if not args.skip_resnet:
            res = Field(ResNet()).to(dtype)
            with torch.no_grad():
                rstar = backward_map(res, xstar)
            report(f"ResNet 10 x 512 single query, autograd [{tag}]", t(lambda: velocity_autograd(res, one, rstar)))
            report(f"ResNet 10 x 512 single query, jacfwd [{tag}]", t(lambda: velocity_jacfwd(res, one, rstar)))
            report(
                f"ResNet 10 x 512 batch of 100, autograd [{tag}]",
                t(lambda: velocity_autograd(res, points(100, dtype), rstar)),
            )


if __name__ == "__main__":
    main()
