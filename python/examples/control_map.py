"""Load a shipped model, draw its control map and a few trajectories against the baseline.

    python python/examples/control_map.py [--model models/best_swirl.safetensors] [--out DIR]

Writes DIR/control_map.png and .svg (two panels: the DGM heading at rest over the plane at
t = 0, and closed-loop trajectories of the DGM controller and of the baseline from a few
states) and prints a table of their reach times and surrogate costs.
"""

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import auv_dgm  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(REPO / "models" / "best_swirl.safetensors"))
    ap.add_argument("--out", default="runs/python_example")
    ap.add_argument("--starts", type=int, default=4, help="number of trajectories")
    ap.add_argument("--seed", type=int, default=7, help="seed of the start states")
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    model = auv_dgm.load(args.model)
    p = model.protocol
    target = np.array(p["target"])

    # The control map: the heading at rest at t = 0 over a grid around the target.
    n = 41
    xs = target[0] + np.linspace(-8.0, 8.0, n)
    ys = target[1] + np.linspace(-8.0, 8.0, n)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(n * n), np.zeros(n * n)])
    theta = model.control(0.0, grid).reshape(n, n)

    fig, (ax_map, ax_traj) = plt.subplots(1, 2, figsize=(11.5, 5.0), constrained_layout=True)
    mesh = ax_map.pcolormesh(xs, ys, theta, cmap="twilight", vmin=-np.pi, vmax=np.pi, shading="nearest")
    step = 4
    ax_map.quiver(
        gx[::step, ::step], gy[::step, ::step],
        np.cos(theta[::step, ::step]), np.sin(theta[::step, ::step]),
        color="black", width=0.004, scale=30,
    )
    bar = fig.colorbar(mesh, ax=ax_map, ticks=[-np.pi, -np.pi / 2, 0, np.pi / 2, np.pi])
    bar.ax.set_yticklabels(["-π", "-π/2", "0", "π/2", "π"])
    bar.set_label("heading θ (rad)")
    ax_map.plot(*target, marker="*", color="white", markersize=14, markeredgecolor="black")
    ax_map.set_title("DGM control at rest, t = 0 s")

    # Trajectories from a few states, DGM (solid) against the baseline (dashed).
    starts = auv_dgm.sample_states(args.starts, seed=args.seed)
    colours = plt.cm.tab10(np.arange(len(starts)))
    rows = []
    for s, c in zip(starts, colours):
        dgm = model.rollout(s)
        base = auv_dgm.baseline_rollout(s, model=model)
        ax_traj.plot(dgm["state"][:, 0], dgm["state"][:, 1], color=c, lw=1.8)
        ax_traj.plot(base["state"][:, 0], base["state"][:, 1], color=c, lw=1.2, ls="--")
        ax_traj.plot(s[0], s[1], "o", color=c, markersize=5)
        rows.append((s, dgm, base))
    # The same box as the map, widened to every trajectory.
    xy = np.vstack([r[1]["state"][:, :2] for r in rows] + [r[2]["state"][:, :2] for r in rows])
    lo = np.minimum(xy.min(axis=0), [xs[0], ys[0]]) - 0.5
    hi = np.maximum(xy.max(axis=0), [xs[-1], ys[-1]]) + 0.5
    ax_traj.set_xlim(lo[0], hi[0])
    ax_traj.set_ylim(lo[1], hi[1])
    circle = plt.Circle(target, p["radius"], color="black", fill=False, lw=1.2)
    ax_traj.add_patch(circle)
    ax_traj.plot([], [], color="gray", lw=1.8, label="DGM")
    ax_traj.plot([], [], color="gray", lw=1.2, ls="--", label="baseline")
    ax_traj.legend(loc="best", frameon=True)
    ax_traj.set_title("closed-loop trajectories")
    for ax in (ax_map, ax_traj):
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
    for ext in ("png", "svg"):
        fig.savefig(out / f"control_map.{ext}", dpi=150)

    def reach(r):
        return f"{r['reach_time']:.2f}" if r["reach_time"] is not None else "not reached"

    print("| start (x, y, vx, vy) | DGM reach (s) | baseline reach (s) | DGM cost | baseline cost |")
    print("|---|---|---|---|---|")
    for s, dgm, base in rows:
        start = ", ".join(f"{v:.2f}" for v in s)
        print(
            f"| {start} | {reach(dgm)} | {reach(base)} | {dgm['surrogate_cost']:.3f} | "
            f"{base['surrogate_cost']:.3f} |"
        )
    print(f"figures -> {out / 'control_map.png'}, {out / 'control_map.svg'}")


if __name__ == "__main__":
    main()
