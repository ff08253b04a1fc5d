"""Solve one RB/NRB decomposition QP with every installed QP backend: answers and timings.

    python examples/compare_qp_backends.py [--quick] [-o DIR]

Writes DIR/qp_backends.png: each backend's time per solve, and how far its object twist is
from the closed form (:func:`planner.project`).
OSQP always comes with planner; pip install "planner[solvers]" adds the others.
"""

import argparse
import time
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

import planner
from planner.plotting import save_figure

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument(
    "-o",
    "--output",
    "--out",
    dest="out",
    type=Path,
    default=Path("."),
    help="folder for the figure",
)
parser.add_argument("--quick", action="store_true", help="20 timed solves each, not 200")
args = parser.parse_args()
matplotlib.use("Agg")  # write files, never open a window
args.out.mkdir(parents=True, exist_ok=True)
repeats = 20 if args.quick else 200

# Three soft fingers on a plate (world frame, m and m/s; contact frames along the world axes):
# split their fingertip twists into the part a rigid motion of the plate explains (RB) and the
# rest (NRB, what must slide), in the norm of eq. A.3 (translation and r-weighted spin).
contacts = np.array([[0.010, 0.010], [-0.012, 0.008], [0.0, -0.012]])
twists = np.array([[3e-3, 0, 0], [-2e-3, 1e-3, 0], [0, 0, 0.1]]).ravel()  # (v_x, v_y, spin)
J = planner.planar_grasp_jacobian(contacts, np.zeros(3))
W = planner.contact_weights(np.linalg.norm(contacts, axis=1))
A, b = planner.pinned_point_constraint(contacts[2])  # the plate turns about finger 3's contact
omega = planner.project(J, twists, W).object_twist[2]  # the free split's plate spin [rad/s]
limit = abs(omega) / 2
cases = {  # name: (the QP's constraints, the equalities of the same answer in closed form)
    "free": ({}, {}),
    "pinned": ({"A": A, "b": b}, {"A": A, "b": b}),
    # A bound on the plate's spin, an inequality: the closed form cannot take it, but the free
    # split breaks it, so it is active and the answer is the closed form with the spin held at
    # the bound. Some backends (clarabel, piqp, proxqp) stop a little inside it (1e-10..1e-8
    # rad/s here); the active-set ones (daqp, quadprog) and OSQP, which polishes, land on it.
    "bounded spin": (
        {"lb": [-np.inf, -np.inf, -limit], "ub": [np.inf, np.inf, limit]},
        {"A": [[0.0, 0.0, 1.0]], "b": [np.sign(omega) * limit]},
    ),
}

solvers = planner.available_qp_solvers()
fig, (ax_time, ax_error) = plt.subplots(1, 2, figsize=(11, 4))
width = 0.8 / len(cases)
for j, (name, (constraints, equalities)) in enumerate(cases.items()):
    answers, seconds = [], []  # the plate twist v_h each backend found, its time per solve
    for solver in solvers:
        start = time.perf_counter()
        for _ in range(repeats):  # each: build the QP, solve it tightly, check its KKT residual
            split = planner.solve_decomposition(J, twists, W, solver=solver, **constraints)
        seconds.append((time.perf_counter() - start) / repeats)
        answers.append(split.object_twist)
    reference = planner.project(J, twists, W, **equalities).object_twist
    errors = [max(np.abs(x - reference).max(), 1e-17) for x in answers]  # floor: log axis
    at = np.arange(len(solvers)) + j * width
    ax_time.bar(at, np.array(seconds) * 1e3, width, label=name)
    ax_error.bar(at, errors, width, label=name)
    print(f"{name}: {', '.join(solvers)} within {max(errors):.1e} of the closed form")
for ax, label in ((ax_time, "time per solve [ms]"), (ax_error, "|v_h - closed form| [m/s, rad/s]")):
    ax.set_xticks(np.arange(len(solvers)) + width * (len(cases) - 1) / 2, solvers)
    ax.set(yscale="log", ylabel=label)
    ax.legend(fontsize=8)
fig.tight_layout()
print(f"wrote {save_figure(fig, args.out / 'qp_backends.png')}")
