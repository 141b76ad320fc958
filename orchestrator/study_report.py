"""Figures and the Markdown report of a study (model.md section 7).

- the probability density of each output from the Monte Carlo samples and
  from the expansion of each order (the paper's figures 2 and 4);
- contours of the energy ratio (and speed) over cadence and F_Xmax with the
  other inputs at their means (figure 3);
- bar charts of the local sensitivities (scaled by each input's standard
  deviation, so that bars compare) and of the Sobol indices.
"""
from __future__ import annotations

import os

import numpy as np

from .output import pyplot as _plt
from .parent_watch import child_result, fork_child
from .pce import Expansion, densities

LABELS = {"mean_surge_velocity": "mean surge velocity V_X [m/s]", "energy_ratio": "energy ratio eta [-]"}


def _save(fig, folder, name):
    """Lay out, write folder/name as PNG, close; returns the path."""
    fig.tight_layout()
    path = os.path.join(folder, name)
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def density_figure(folder, output, y_mc, fits):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    lo, hi = np.percentile(y_mc, [0.1, 99.9])
    pad = 0.15 * (hi - lo)
    grid = np.linspace(lo - pad, hi + pad, 300)
    ax.hist(y_mc, bins=min(60, max(10, len(y_mc) // 12)), density=True, alpha=0.35,
            color="grey", label=f"Monte Carlo ({len(y_mc)} samples)")
    orders = sorted(fits, key=int)
    # every order on the same 20,000 Monte Carlo inputs, the basis built once
    for p, dens in zip(orders, densities([fits[p] for p in orders], grid, n=20_000, seed=1)):
        ax.plot(grid, dens, label=f"PCE order {p}")
    ax.set_xlabel(LABELS[output])
    ax.set_ylabel("probability density")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, folder, f"density_{output}.png")


def contour_figure(folder, output, expansion, inputs):
    """Output over cadence and F_Xmax (all peak-force inputs together), others at their means."""
    cad = [k for k, i in enumerate(inputs) if i["key"] == "technique.cadence"]
    force = [k for k, i in enumerate(inputs) if i["key"].endswith("fx_max")]
    if not cad or not force:
        return None
    plt = _plt()
    c, f0 = cad[0], force[0]
    means = np.array([i["mean"] for i in inputs], dtype=float)
    stds = np.array([i["std"] for i in inputs], dtype=float)
    r = np.linspace(means[c] - 3 * stds[c], means[c] + 3 * stds[c], 61)
    F = np.linspace(means[f0] - 3 * stds[f0], means[f0] + 3 * stds[f0], 61)
    R, FF = np.meshgrid(r, F)
    pts = np.repeat(means[None, :], R.size, axis=0)
    pts[:, c] = R.ravel()
    for k in force:
        pts[:, k] = means[k] + (FF.ravel() - means[f0]) * stds[k] / stds[f0]
    Z = expansion.predict(pts).reshape(R.shape)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    cs = ax.contourf(R, FF, Z, levels=20, cmap="viridis")
    ax.contour(R, FF, Z, levels=10, colors="k", linewidths=0.4)
    fig.colorbar(cs, ax=ax, label=LABELS[output])
    ax.set_xlabel(f"cadence [{inputs[c]['unit']}]")
    ax.set_ylabel(f"F_Xmax [{inputs[f0]['unit']}]" + (" (every seat)" if len(force) > 1 else ""))
    return _save(fig, folder, f"contour_{output}.png")


def bars_figure(folder, output, entry, inputs):
    plt = _plt()
    names = [i["name"] for i in inputs]
    std = {i["name"]: i["std"] for i in inputs}
    scaled = [entry["sensitivities"][n] * std[n] for n in names]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    axes[0].bar(names, scaled, color="tab:blue")
    axes[0].set_ylabel(f"change per standard deviation [{entry['unit']}]")
    axes[0].set_title("local sensitivity x std")
    x = np.arange(len(names))
    axes[1].bar(x - 0.2, [entry["sobol_first"][n] for n in names], 0.4, label="first order")
    axes[1].bar(x + 0.2, [entry["sobol_total"][n] for n in names], 0.4, label="total")
    axes[1].set_xticks(x, names)
    axes[1].set_title("Sobol indices")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.tick_params(axis="x", rotation=45, labelsize=8)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(LABELS[output])
    return _save(fig, folder, f"sensitivities_{output}.png")


# what the study file's engine.drive means, in the report (docs/studies.md)
DRIVE_TEXT = {
    "measured": "Drive time: the scenario's law at each sample's rate (the paper's model; "
                "`[engine] drive = \"water\"` finds each sample's own from the blades' slip).",
    "water": "Drive time: each sample's own, at which its blades slip through the water as the "
             "quasi-steady blade law asks of their forces (`[engine] drive = \"water\"`).",
}


def write_report(folder, study, summary, expansions, samples_by_output, wall_time):
    """Figures and report.md into ``folder``; returns the report path."""
    inputs = study["inputs"]
    lines = [f"# Study {os.path.basename(study['path'])}", "",
             f"Scenario `{study['scenario']}`, sampler {study['sampler']}, {summary['samples']} samples "
             f"(seed {study['seed']}), {summary['failed']} failed; wall time {wall_time:.1f} s.", "",
             *([f"Crew `{study['crew']}` seated bow to stroke: {', '.join(study['crew_order'])} (each "
                "seat's mass, stature, peak force and curve the crew file's; an input replaces its "
                "seat's value).", ""] if study.get("crew") else []),
             DRIVE_TEXT[study.get("engine", {}).get("drive", "measured")], "",
             "| input | key | distribution | mean | std | unit |", "| --- | --- | --- | --- | --- | --- |"]
    for i in inputs:
        lines.append(f"| {i['name']} | {i['key']} | {i['distribution']} | {i['mean']} | {i['std']} | {i['unit']} |")
    outputs = list(summary["outputs"].items())

    def figures(out, entry):
        fits = {p: Expansion.from_dict(d) for p, d in expansions[out].items()}
        best = fits[str(entry["order"])]
        return [density_figure(folder, out, samples_by_output[out], fits),
                contour_figure(folder, out, best, inputs), bars_figure(folder, out, entry, inputs)]

    # the last output's figures in a forked process while this one draws the
    # others (the figures are independent files; the report is written here)
    child = fork_child(_draw_in_child, figures, *outputs[-1]) if len(outputs) > 1 else None
    figures_of = {out: figures(out, entry) for out, entry in outputs[:len(outputs) - (child is not None)]}
    if len(outputs) > len(figures_of):
        out, entry = outputs[-1]
        got = _finish_figures(child)
        figures_of[out] = got if got is not None else figures(out, entry)
    for out, entry in outputs:
        figs = figures_of[out]
        lines += ["", f"## {LABELS[out]}", "",
                  f"Mean {entry['mean']:.6g} {entry['unit']}, standard deviation {entry['std']:.4g} "
                  f"(samples: {entry['sample_mean']:.6g}, {entry['sample_std']:.4g}). "
                  f"Order chosen by leave-one-out error: {entry['order']}.", "",
                  "| order | leave-one-out error (normalised) |", "| --- | --- |"]
        lines += [f"| {p} | {e:.3e} |" for p, e in sorted(entry["errors_by_order"].items(), key=lambda t: int(t[0]))]
        lines += ["", "| input | sensitivity | unit | first-order Sobol | total Sobol |",
                  "| --- | --- | --- | --- | --- |"]
        for i in inputs:
            n = i["name"]
            lines.append(f"| {n} | {entry['sensitivities'][n]:.4g} | {entry['sensitivity_units'][n]} | "
                         f"{entry['sobol_first'][n]:.4f} | {entry['sobol_total'][n]:.4f} |")
        if entry["equivalences"]:
            lines += ["", "Equivalences (newtons of F_Xmax with the same effect on this output):", ""]
            for n, q in entry["equivalences"].items():
                lines.append(f"- one {q['per']} of {n}: {q['newtons_of_fx_max']:.2f} N")
        lines += [""] + [f"![{os.path.basename(f)}]({os.path.basename(f)})" for f in figs if f]
    path = os.path.join(folder, "report.md")
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    os.replace(tmp, path)
    return path


def _draw_in_child(pipe, figures, out, entry):
    """figures(out, entry) in a forked child (parent_watch.fork_child), sent back."""
    try:
        pipe.send(figures(out, entry))
    except BaseException:       # noqa: BLE001 (the parent draws them again and meets the error)
        pipe.send(None)


def _finish_figures(child):
    """The child's list of figure paths, or None if it failed (or was never started)."""
    if child is None:
        return None
    got, exitcode = child_result(child)
    return got if exitcode == 0 else None
