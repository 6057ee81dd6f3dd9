"""Figures of the analyses, written as PNG files (matplotlib, Agg)."""
from __future__ import annotations

import itertools

import numpy as np

from ..matching.io import pyplot, save_figure


def _save(fig, path, crop=False):
    """tight_layout, then the PNG as laid out, or cropped to what is drawn where that
    stands outside the layout (3-D axes' margins, a legend beside the panels)."""
    fig.tight_layout()
    return save_figure(fig, path, crop=crop)


def main_effects(runs, factors, column, ylabel, path, title):
    """One panel per factor: the mean of ``column`` at each level, the grand mean dashed."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(factors), figsize=(3.2 * len(factors), 3.2), sharey=True, squeeze=False)
    grand = runs[column].mean()
    for ax, f in zip(axes[0], factors):
        m = runs.groupby(f, sort=True)[column].mean()
        ax.plot([str(v) for v in m.index], m.to_numpy(), "o-", color="tab:blue")
        ax.axhline(grand, ls="--", color="grey", lw=1)
        ax.set_xlabel(f)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    fig.suptitle(title)
    return _save(fig, path)


def interactions(runs, factors, column, path, title):
    """Interaction plots: for each factor pair, the mean of ``column`` against the first
    factor's levels, one line per level of the second."""
    plt = pyplot()
    pairs = list(itertools.combinations(factors, 2))
    fig, axes = plt.subplots(1, len(pairs), figsize=(3.6 * len(pairs), 3.2), squeeze=False)
    for ax, (a, b) in zip(axes[0], pairs):
        m = runs.groupby([b, a], sort=True)[column].mean()
        for lvl in sorted(runs[b].unique()):
            s = m.loc[lvl]
            ax.plot([str(v) for v in s.index], s.to_numpy(), "o-", label=f"{b}={lvl}")
        ax.set_xlabel(a)
        ax.set_ylabel(column)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def contour_surface(model, factors, i, j, path_contour, path_surface, fixed_coded=None, points=60):
    """Contour and 3-D surface of the fitted model over factors i and j (natural units),
    the other factors at ``fixed_coded`` (default: centre)."""
    plt = pyplot()
    k = len(factors)
    fixed = np.zeros(k) if fixed_coded is None else np.asarray(fixed_coded, float)
    ci = np.linspace(-1.0, 1.0, points) * max(1.0, _extent(model, i))
    cj = np.linspace(-1.0, 1.0, points) * max(1.0, _extent(model, j))
    A, B = np.meshgrid(ci, cj)
    X = np.tile(fixed, (A.size, 1))
    X[:, i], X[:, j] = A.ravel(), B.ravel()
    Z = model.predict_coded(X).reshape(A.shape)
    NA, NB = factors[i].to_natural(A), factors[j].to_natural(B)
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    cs = ax.contourf(NA, NB, Z, levels=14, cmap="viridis")
    ax.contour(NA, NB, Z, levels=14, colors="k", linewidths=0.4)
    fig.colorbar(cs, ax=ax, label=model.response)
    ax.set_xlabel(factors[i].name)
    ax.set_ylabel(factors[j].name)
    title = f"{model.response}: contour"
    if model.stationary and "natural" in model.stationary:
        s = model.stationary["natural"]
        x, y = s[factors[i].name], s[factors[j].name]
        inside = NA.min() <= x <= NA.max() and NB.min() <= y <= NB.max()
        if inside:
            ax.plot(x, y, "r*", ms=12, label=model.stationary["kind"])
            ax.legend(fontsize=8)
        else:
            # marking it would stretch the axes away from the region that was run
            title += f"\n({model.stationary['kind']} outside: {factors[i].name}={x:.3g}, {factors[j].name}={y:.3g})"
        ax.set_xlim(NA.min(), NA.max())
        ax.set_ylim(NB.min(), NB.max())
    ax.set_title(title, fontsize=10)
    out1 = _save(fig, path_contour)
    fig = plt.figure(figsize=(5.6, 4.4))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(NA, NB, Z, cmap="viridis", linewidth=0)
    ax.set_xlabel(factors[i].name)
    ax.set_ylabel(factors[j].name)
    ax.set_zlabel(model.response)
    ax.set_title(f"{model.response}: surface")
    out2 = _save(fig, path_surface, crop=True)
    return out1, out2


def _extent(model, i):
    exog = model._model.model.exog
    return float(np.abs(exog[:, 1 + i]).max())


def desirability_plane(Dfun, factors, i, j, x_opt, path, extent, points=60):
    plt = pyplot()
    ci = np.linspace(-extent[i], extent[i], points)
    cj = np.linspace(-extent[j], extent[j], points)
    A, B = np.meshgrid(ci, cj)
    Z = np.zeros_like(A)
    for r in range(points):
        for c in range(points):
            x = np.array(x_opt, float)
            x[i], x[j] = A[r, c], B[r, c]
            Z[r, c] = Dfun(x)
    NA, NB = factors[i].to_natural(A), factors[j].to_natural(B)
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    cs = ax.contourf(NA, NB, Z, levels=np.linspace(0, 1, 21), cmap="magma")
    fig.colorbar(cs, ax=ax, label="composite desirability D")
    ax.plot(factors[i].to_natural(x_opt[i]), factors[j].to_natural(x_opt[j]), "c*", ms=14, label="optimum")
    ax.set_xlabel(factors[i].name)
    ax.set_ylabel(factors[j].name)
    ax.legend(fontsize=8)
    ax.set_title("composite desirability")
    return _save(fig, path)


def profiles(predict, goals, factors, x_opt, extent, path, points=50):
    """Minitab-style optimisation plot: rows = responses, columns = factors; each panel the
    predicted response along one factor through the optimum."""
    plt = pyplot()
    fig, axes = plt.subplots(len(goals), len(factors), figsize=(3.0 * len(factors), 2.3 * len(goals)),
                             squeeze=False)
    for c, f in enumerate(factors):
        grid = np.linspace(-extent[c], extent[c], points)
        ys = []
        for v in grid:
            x = np.array(x_opt, float)
            x[c] = v
            ys.append(predict(x))
        for r, g in enumerate(goals):
            ax = axes[r][c]
            ax.plot(f.to_natural(grid), [y[g.response] for y in ys], color="tab:blue")
            ax.axvline(f.to_natural(x_opt[c]), color="red", lw=1)
            if r == len(goals) - 1:
                ax.set_xlabel(f.name)
            if c == 0:
                ax.set_ylabel(g.response)
            ax.grid(alpha=0.3)
    fig.suptitle("responses through the optimum")
    return _save(fig, path)


def predicted_vs_observed(table, response, path):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 4.2))
    lo, hi = table["pi_low"].to_numpy(), table["pi_high"].to_numpy()
    fit = table["fit"].to_numpy()
    obs = table["observed"].to_numpy()
    ax.errorbar(obs, fit, yerr=[fit - lo, hi - fit], fmt="o", capsize=4, label="predicted (95% PI)")
    m, M = np.nanmin(np.r_[obs, lo]), np.nanmax(np.r_[obs, hi])
    pad = 0.05 * (M - m + 1e-9)
    ax.plot([m - pad, M + pad], [m - pad, M + pad], "k--", lw=1, label="predicted = observed")
    labels = table["setting"].astype(str).tolist() if "setting" in table else [str(k) for k in range(1, len(obs) + 1)]
    for label, o, f in zip(labels, obs, fit):
        ax.annotate(label, (o, f), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.set_xlabel(f"observed {response}")
    ax.set_ylabel(f"predicted {response}")
    ax.legend(fontsize=8)
    ax.set_title("validation")
    return _save(fig, path)


def residual_plots(model, path):
    """Minitab's residual plots of a fitted surface: the normal probability plot of the
    standardized residuals, and the residuals against the fitted values."""
    from scipy import stats   # deferred: only the figures need it here
    plt = pyplot()
    res = model._model
    resid = np.asarray(res.resid, float)
    fitted = np.asarray(res.fittedvalues, float)
    s = float(np.sqrt(res.mse_resid)) if res.df_resid > 0 else 0.0
    std = resid / s if s > 0 else resid
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.2))
    (osm, osr), (slope, intercept, _) = stats.probplot(std, dist="norm")
    a.plot(osr, 100 * stats.norm.cdf(osm), "o", ms=5)
    line = np.linspace(osr.min(), osr.max(), 2) if len(osr) else np.zeros(2)
    a.plot(line, 100 * stats.norm.cdf((line - intercept) / slope) if slope else line, "r-", lw=1)
    a.set_xlabel("standardized residual")
    a.set_ylabel("percent")
    a.set_title("normal probability plot")
    a.grid(alpha=0.3)
    b.plot(fitted, std, "o", ms=5)
    b.axhline(0, color="k", lw=1, ls="--")
    b.set_xlabel(f"fitted {model.response}")
    b.set_ylabel("standardized residual")
    b.set_title("versus fits")
    b.grid(alpha=0.3)
    fig.suptitle(f"residual plots for {model.response}")
    return _save(fig, path)


def pareto(model, path, alpha=0.05):
    """Pareto chart of the standardized effects (|t| of each coded term), with the t value
    beyond which an effect is significant at ``alpha``."""
    from scipy import stats   # deferred, as above
    plt = pyplot()
    res = model._model
    labels = list(model.coded.iloc[1:, 0].astype(str).str.strip())
    t = np.abs(np.asarray(res.tvalues, float)[1:])
    order = np.argsort(t)
    fig, ax = plt.subplots(figsize=(6.5, 0.45 * len(t) + 1.6))
    ax.barh(np.arange(len(t)), np.nan_to_num(t[order]), color="#4a7ab5")
    ax.set_yticks(np.arange(len(t)))
    ax.set_yticklabels([labels[i] for i in order])
    if res.df_resid > 0:
        crit = float(stats.t.ppf(1 - alpha / 2, res.df_resid))
        ax.axvline(crit, color="r", ls="--", lw=1)
        ax.text(crit, len(t) - 0.4, f" {crit:.3g}", color="r", fontsize=9, va="top")
    ax.set_xlabel("standardized effect (|t|)")
    ax.set_title(f"Pareto chart of the standardized effects ({model.response}, alpha = {alpha:g})")
    return _save(fig, path)


def main_effects_overlay(data, factors, responses, path, title):
    """Main effects of several responses on shared axes, one line each (the same response
    under each condition, say): one panel per factor, the mean of each at each level."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(factors), figsize=(3.6 * len(factors) + 1.6, 3.6),
                             sharey=True, squeeze=False)
    for ax, f in zip(axes[0], factors):
        for r in responses:
            m = data.groupby(f, sort=True)[r].mean()
            ax.plot([str(v) for v in m.index], m.to_numpy(), "o-", label=r)
        ax.set_xlabel(f)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("mean")
    axes[0][-1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle(title)
    return _save(fig, path, crop=True)


def desirability_bars(ds: dict, D: float, predicted: dict, path):
    """Each response's individual desirability at the optimum (across conditions: one bar per
    condition), its predicted value on the bar, and the composite D as a line."""
    plt = pyplot()
    names = list(ds)
    fig, ax = plt.subplots(figsize=(1.1 * len(names) + 2.5, 3.8))
    bars = ax.bar(range(len(names)), [ds[n] for n in names], color="#4a7ab5")
    for b, n in zip(bars, names):
        ax.text(b.get_x() + b.get_width() / 2, b.get_height() + 0.02, f"{predicted[n]:.3g}",
                ha="center", fontsize=8)
    ax.axhline(D, color="r", ls="--", lw=1.2, label=f"composite D = {D:.3f}")
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names, rotation=30, ha="right", fontsize=9)
    ax.set_ylim(0, 1.12)
    ax.set_ylabel("individual desirability d")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("desirability at the optimum (predicted value on each bar)", fontsize=10)
    return _save(fig, path)


def optimisation_history(history, objectives: list[str], directions: list[str], path):
    """Each objective's value per trial (dots) and the best so far (a step line)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(objectives), figsize=(4.2 * len(objectives), 3.2), squeeze=False)
    for ax, name, direction in zip(axes[0], objectives, directions):
        t = history["trial"].to_numpy()
        y = history[name].to_numpy(float)
        ok = np.isfinite(y)
        ax.plot(t[ok], y[ok], "o", ms=4, color="tab:blue", label="trial")
        best = np.fmin.accumulate(np.where(ok, y, np.inf)) if direction == "minimize" else \
            np.fmax.accumulate(np.where(ok, y, -np.inf))
        keep = np.isfinite(best)
        ax.step(t[keep], best[keep], where="post", color="tab:red", label="best so far")
        ax.set_xlabel("trial")
        ax.xaxis.get_major_locator().set_params(integer=True)      # trials are counted
        ax.set_ylabel(f"{name} ({direction})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("optimisation history")
    return _save(fig, path)


def importances(table, path):
    """Horizontal bars: each factor's importance per objective."""
    plt = pyplot()
    names = list(table["factor"])
    cols = [c for c in table.columns if c != "factor"]
    fig, ax = plt.subplots(figsize=(5.5, 0.45 * len(names) * max(1, len(cols)) + 1.2))
    h = 0.8 / max(1, len(cols))
    for k, c in enumerate(cols):
        ax.barh(np.arange(len(names)) + k * h, table[c].to_numpy(float), height=h, label=c)
    ax.set_yticks(np.arange(len(names)) + 0.4 - h / 2, names)
    ax.invert_yaxis()
    ax.set_xlabel("importance (PED-ANOVA)")
    if len(cols) > 1:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="x")
    return _save(fig, path)


def pareto_front(history, a: str, b: str, front_trials, chosen, path):
    """Every trial in the plane of two objectives, the Pareto front joined, the chosen point
    ringed."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.6, 4.0))
    ax.plot(history[a], history[b], "o", ms=4, color="lightgrey", label="trial")
    front = history[history["trial"].isin(front_trials)].sort_values(a)
    ax.plot(front[a], front[b], "o-", color="tab:red", label="Pareto front")
    pick = history[history["trial"] == chosen]
    ax.plot(pick[a], pick[b], "o", ms=12, mfc="none", mec="black", label="confirmed")
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)
