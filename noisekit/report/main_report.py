"""The main job, ``noisekit report``: the paper reproduction, the default design sweep and
the finite-time note, with ``reports/README.md`` as their index (presentation layer).
"""

from __future__ import annotations

import time
from pathlib import Path

from ..sensor.design import SensorDesign
from ..storage import check_output_folder, write_text_atomic
from ..study.efficiency import efficiency_study
from ..study.flow import load_flow
from ..study.reproduce import reproduce
from ..study.sweep import (
    SweepConfig,
    check_parallel,
    default_grid,
    run_sweep,
    shortest_times,
)
from ..study.tracking import tracking_study
from .design_report import answer, answer_table, shortest_table, write_design_report
from .finite_time_report import write_finite_time_report
from .generalizations_report import write_generalizations_report
from .information_report import write_information_report
from .reproduction_report import write_reproduction_report

__all__ = ["run_report", "EFFICIENCY_TIMES", "TRACKING_REALIZATIONS"]

EFFICIENCY_TIMES = (5e-3, 2e-2, 0.1, 1.0)  # s, the frozen robot's efficiency study
TRACKING_REALIZATIONS = 10  # noise draws per geometry and window count in the tracking study


def run_report(out="reports", *, realizations: int = 30, seed: int = 0, workers=None,
               scheduler=None, progress: bool = True, version: str = "") -> dict:
    """Run everything and write the index; returns the paths and the headline answer.

    Every option is checked before anything is computed or written.
    """
    out = check_output_folder(out, "out")
    config = SweepConfig(realizations=realizations, seed=seed)
    check_parallel(workers, scheduler)
    t0 = time.perf_counter()
    rep = reproduce(seed=seed)
    page_rep = write_reproduction_report(rep, out, command=f"noisekit report --out {out}",
                                         seed=seed, version=version)
    t1 = time.perf_counter()
    table = run_sweep(default_grid(), config, workers=workers, scheduler=scheduler,
                      cache_dir=str(out / ".cache" / "sweep"), progress=progress)
    shortest = shortest_times(table)
    sweep_s = time.perf_counter() - t1
    design = write_design_report(table, shortest, out,
                                 command=f"noisekit report --out {out} --realizations "
                                         f"{realizations} --seed {seed}",
                                 seed=seed, version=version, seconds=sweep_s)
    reference = SensorDesign.from_coverage(30, 0.5, 1e-6)
    write_finite_time_report(reference, out, f"noisekit report --out {out}", version)
    flow = load_flow()
    scenarios = write_generalizations_report(out, flow=flow, seed=seed, version=version,
                                             command=f"noisekit report --out {out}")
    efficiency, per_geometry = efficiency_study(flow, reference, EFFICIENCY_TIMES,
                                                realizations=realizations, seed=seed)
    tracking, _ = tracking_study(flow, reference, realizations=TRACKING_REALIZATIONS,
                                 seed=seed)
    limit = write_information_report(efficiency, per_geometry, tracking, table, out,
                                     command=f"noisekit report --out {out}", seed=seed,
                                     version=version)

    ans = answer(shortest)
    lines = [
        "# noisekit reports",
        "",
        f"Written by `noisekit report --out {out}` (noisekit {version}, seed {seed}) in "
        f"{time.perf_counter() - t0:.0f} s. Every page states the command that made it.",
        "",
        "## The design answer",
        "",
        "Reference design: n = 30 sensors, coverage 0.5, g = 8 (analytic SNR_n about 210, "
        "23 dB, at 5 ms and 1 Pa: the paper's), robot frozen during each average, Monte Carlo "
        "over the 200 stored test geometries. Three columns: the paper's estimators, the "
        "efficient estimators, and what any estimator could reach (information bound).",
        "",
        answer_table(table, rotation=False),
        "",
        shortest_table(shortest, rotation=False),
        "",
        "While the robot turns during a single average, the pattern is smeared and every "
        "family loses the direction at long times (the design page's 'Robot turning' "
        "section); tracking over a sequence of short windows is the way out.",
        "",
        "## Pages",
        "",
        f"- [Paper reproduction]({page_rep.name}): every number of the paper beside ours "
        "(noise-free estimators), with figures.",
        f"- [At the information limit]({Path(limit['page']).name}): the efficient "
        "estimators against the bound geometry by geometry; tracking a turning robot over "
        "a sequence of windows; operations per estimate.",
        f"- [Design tables]({Path(design['page']).name}): SNR and end-to-end errors over sensor "
        "count, size, shape, averaging time and flow speed; shortest times; rotation cost; "
        "plausibility flag.",
        f"- [Generalizations]({Path(scenarios['page']).name}): the paper's curved vessel, "
        "elongated robot, cells, four robots and locomotion with the straight-vessel "
        "estimators, beside the paper's tables.",
        "- [Finite-time SNR correction](finite_time.md) and "
        "[finite_time.csv](finite_time.csv).",
        "- [Benchmarks](benchmarks.md).",
        "",
        "## Figures",
        "",
        *[f"![{k}]({v})" for k, v in {**design["figures"], **limit["figures"]}.items()],
        "",
    ]
    index = write_text_atomic(out / "README.md", "\n".join(lines))
    return {"index": str(index), "reproduction": str(page_rep), **design,
            "information_limit": limit["page"],
            "answer": ans, "seconds": time.perf_counter() - t0}
