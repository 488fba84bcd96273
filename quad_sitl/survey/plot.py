"""The survey picture: farm outline, panel rows, the flown track and every footprint (PNG)."""

from __future__ import annotations

from pathlib import Path

from quad_sitl.survey.plan import SurveyPlan


def save_coverage_plot(plan: SurveyPlan, report: dict, track_ac: list[tuple[float, float]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    fig, ax = plt.subplots(figsize=(9, 6.5))
    ax.add_patch(Polygon(plan.polygon_ac, closed=True, fill=False, lw=1.5, ec="k", label="farm"))
    for fp in report["footprints"]:
        if fp:
            ax.add_patch(Polygon(fp, closed=True, fc="tab:orange", ec="tab:orange", alpha=0.08, lw=0.4))
    for row, res in zip(plan.rows, report["rows"]):
        ax.plot([row.a_start_m, row.a_end_m], [row.c_m, row.c_m], lw=2.2,
                color="tab:green" if res["ok"] else "tab:red")
    if track_ac:
        ax.plot([a for a, _ in track_ac], [c for _, c in track_ac], lw=0.8, color="tab:blue", label="track")
    ax.plot([], [], color="tab:green", lw=2.2, label="panel row covered")
    ax.plot([], [], color="tab:red", lw=2.2, label="panel row not covered")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("along the rows, m")
    ax.set_ylabel("across the rows, m")
    side = report["side_overlap_min"]
    ax.set_title(f"{report['pictures']} pictures, {report['lines_flown']} lines; "
                 f"front overlap wanted {plan.spec.front_overlap:.0%}, side "
                 f"{'-' if side is None else f'{side:.0%}'} (wanted {plan.spec.side_overlap:.0%})")
    ax.legend(loc="upper right", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
