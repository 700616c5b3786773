"""Figures shared by experiments (the stepping figures of Figs. 5-7), from the log alone."""
from __future__ import annotations

import pathlib

import numpy as np


def pushes_from_log(log) -> list[dict]:
    t = log["time"][:, 0]
    on = np.linalg.norm(log["push_force"], axis=1) > 0
    out, i = [], 0
    while i < len(t):
        if on[i]:
            j = i
            while j + 1 < len(t) and on[j + 1]:
                j += 1
            out.append({"start": float(t[i]), "duration": float(t[j] - t[i]), "force": log["push_force"][i].tolist()})
            i = j + 1
        else:
            i += 1
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def stepping_figures(log, folder: pathlib.Path) -> None:
    plt = _plt()
    t = log["time"][:, 0]
    com, vel = log["com_position"], log["com_velocity"]
    feet = log["foot_position"]
    td = np.unique(log["robot_touchdown_time"][log["robot_touchdown_time"] > 0])
    k_td = np.searchsorted(t, td).clip(0, len(t) - 1)
    pt = log["robot_plan_time"]
    ch = np.nonzero(np.diff(pt) != 0)[0] + 1
    # Fig. 6b-c: CoM x and y against the planner's one-step predictions of the switching state
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for i, (axis, name) in enumerate(((0, "x"), (1, "y"))):
        ax[i].plot(t, com[:, axis], "b", lw=1, label=f"CoM {name} (truth)")
        for c in ch:
            later = td[td > pt[c]]
            if len(later):
                pred = log[f"robot_plan_switch_{name}"][c]
                ax[i].plot([pt[c], later[0]], [com[c, axis], pred], "r-", lw=0.8)
                ax[i].plot(later[0], pred, "r.", ms=4)
        ax[i].set_ylabel(f"{name} [m]")
    ax[0].set_title("Fig. 6b-c: CoM and the planner's predicted switching states (red)")
    ax[1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(folder / "fig6bc_com_vs_prediction.png", dpi=90)
    plt.close(fig)
    # Fig. 6d: task tracking
    quat = log["base_quaternion_wxyz"]
    w, x, y, z = quat.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x ** 2 + y ** 2))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    ax[0].plot(t, com[:, 2], "r", label="CoM height")
    ax[0].plot(t, log["robot_com_height_des"], "b--", label="set point")
    ax[0].legend(fontsize=8)
    ax[0].set_ylabel("m")
    ax[1].plot(t, roll, label="roll")
    ax[1].plot(t, pitch, label="pitch")
    ax[1].axhline(0.05, color="k", lw=0.5, ls=":")
    ax[1].axhline(-0.05, color="k", lw=0.5, ls=":")
    ax[1].legend(fontsize=8)
    ax[1].set_ylabel("rad")
    ax[1].set_xlabel("time [s]")
    ax[0].set_title("Fig. 6d: task tracking (dotted: the paper's 0.05 rad bound)")
    fig.tight_layout()
    fig.savefig(folder / "fig6d_task_tracking.png", dpi=90)
    plt.close(fig)
    # Figs. 5a-b / 6e: phase portraits with the footsteps
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, name in enumerate(("x", "y")):
        ax[i].plot(com[:, i], vel[:, i], "b", lw=0.6)
        for k in k_td:
            ax[i].plot(feet[k, i], 0.0, "kx", ms=5)
            ax[i].plot(feet[k, 3 + i], 0.0, "kx", ms=5)
        ax[i].set_xlabel(f"CoM {name} [m] (x: footsteps)")
        ax[i].set_ylabel(f"CoM velocity {name} [m/s]")
    ax[0].set_title("Figs. 5a / 6e: sagittal phase portrait")
    ax[1].set_title("Fig. 5b: lateral phase portrait")
    fig.tight_layout()
    fig.savefig(folder / "fig5_6e_phase_portraits.png", dpi=90)
    plt.close(fig)
    # Fig. 7: knee torques commanded vs measured, phases shaded
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    phase = log["robot_phase"]
    colors = {2: "#ffe0b0", 3: "#d0f0d0", 4: "#d0e0ff", 5: "#ffe0b0"}
    for i, (j, name) in enumerate(((5, "right knee"), (2, "left knee"))):
        ax[i].plot(t, log["torque_command"][:, j], "b:", lw=1, label="commanded")
        ax[i].plot(t, log["spring_torque"][:, j], "r", lw=0.8, label="measured (spring)")
        ax[i].set_ylabel(f"{name} [N m]")
        for p, col in colors.items():
            ax[i].fill_between(t, 0, 1, where=phase == p, color=col, alpha=0.5, transform=ax[i].get_xaxis_transform(), lw=0)
    ax[0].legend(fontsize=8)
    ax[0].set_title("Fig. 7: knee torques (orange: transitions, green: lifting, blue: landing)")
    ax[1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(folder / "fig7_knee_torques.png", dpi=90)
    plt.close(fig)
