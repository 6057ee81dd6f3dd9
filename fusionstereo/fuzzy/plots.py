"""Figures of a fuzzy system: membership functions and the control surface (as gensurf)."""
from __future__ import annotations

import numpy as np

from ..matching.io import pyplot, save_figure


def surface_figure(system, path, inputs=(0, 1), output=0, points=61, exact=True):
    """Control surface over two inputs (others at their range midpoints) beside every
    variable's membership functions; one input gives the control curve."""
    plt = pyplot()
    variables = system.inputs + system.outputs
    mids = [0.5 * (v.range[0] + v.range[1]) for v in system.inputs]
    n_mf = len(variables)
    fig = plt.figure(figsize=(11, max(4.5, 1.9 * n_mf)))
    gs = fig.add_gridspec(n_mf, 2, width_ratios=[1, 1.5])
    for i, v in enumerate(variables):
        ax = fig.add_subplot(gs[i, 0])
        x = np.linspace(v.range[0], v.range[1], 501)
        if v in system.outputs and system.kind == "sugeno":
            _singletons(ax, v, mids)
        elif not v.terms:
            ax.text(0.5, 0.5, "no terms: read by linear outputs alone", ha="center",
                    va="center", transform=ax.transAxes, fontsize=8)
        else:
            for t in v.terms:
                ax.plot(x, t.degree(x), label=t.name)
            ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
        ax.set_title(f"{'input' if v in system.inputs else 'output'} {v.name}", fontsize=9)
        ax.set_ylim(-0.02, 1.05)
        ax.tick_params(labelsize=7)
    out_var = system.outputs[output]
    if len(system.inputs) == 1:
        ax = fig.add_subplot(gs[:, 1])
        x = np.linspace(*system.inputs[0].range, points * 4)
        y = system.evaluate(x, exact=exact)
        ax.plot(x, y if len(system.outputs) == 1 else y[output])
        ax.set_xlabel(system.inputs[0].name)
        ax.set_ylabel(out_var.name)
    else:
        i, j = inputs
        a = np.linspace(*system.inputs[i].range, points)
        b = np.linspace(*system.inputs[j].range, points)
        A, B = np.meshgrid(a, b)
        args = [np.full(A.shape, m) for m in mids]
        args[i], args[j] = A, B
        Z = system.evaluate(*args, exact=exact)
        Z = Z if len(system.outputs) == 1 else Z[output]
        ax = fig.add_subplot(gs[:, 1], projection="3d")
        ax.plot_surface(A, B, Z, cmap="viridis", linewidth=0, antialiased=True)
        ax.set_xlabel(system.inputs[i].name)
        ax.set_ylabel(system.inputs[j].name)
        ax.set_zlabel(out_var.name)
        ax.view_init(elev=28, azim=-130)
    fig.suptitle(f"{system.name}: {len(system.rules)} rules, {system.kind}, "
                 f"{system.defuzz}", fontsize=11)
    fig.tight_layout()
    save_figure(fig, path)


def _singletons(ax, variable, mids):
    """A Sugeno output's terms as singletons of height 1 at their values: a constant's, a
    linear term's with the inputs at their midpoints (as the surface holds the others)."""
    values = []
    for k, t in enumerate(variable.terms):
        linear = t.kind != "constant"
        value = (t.params[-1] + sum(c * m for c, m in zip(t.params, mids))) if linear else t.params[0]
        values.append(value)
        ax.vlines(value, 0.0, 1.0, color=f"C{k % 10}")
        ax.plot([value], [1.0], "o", color=f"C{k % 10}", markersize=3,
                label=t.name + (" (inputs at midpoints)" if linear else ""))
    lo, hi = variable.range
    ax.set_xlim(min([lo, *values]), max([hi, *values]))
    ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
