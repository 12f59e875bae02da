"""The main job, ``noisekit report``: the paper reproduction, the default design sweep and
the finite-time note, with ``reports/README.md`` as their index (presentation layer).
"""

from __future__ import annotations

import time
from pathlib import Path

from ..sensor.design import SensorDesign
from ..storage import check_output_folder, write_text_atomic
from ..study.reproduce import reproduce
from ..study.sweep import (
    SweepConfig,
    check_parallel,
    default_grid,
    run_sweep,
    shortest_times,
)
from .design_report import answer, answer_table, shortest_table, write_design_report
from .finite_time_report import write_finite_time_report
from .reproduction_report import write_reproduction_report

__all__ = ["run_report"]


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
    write_finite_time_report(SensorDesign.from_coverage(30, 0.5, 1e-6), out,
                             f"noisekit report --out {out}", version)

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
        f"- [Design tables]({Path(design['page']).name}): SNR and end-to-end errors over sensor "
        "count, size, shape, averaging time and flow speed; shortest times; rotation cost; "
        "plausibility flag.",
        "- [Finite-time SNR correction](finite_time.md) and "
        "[finite_time.csv](finite_time.csv).",
        "- [Benchmarks](benchmarks.md).",
        "",
        "## Figures",
        "",
        *[f"![{k}]({v})" for k, v in design["figures"].items()],
        "",
    ]
    index = write_text_atomic(out / "README.md", "\n".join(lines))
    return {"index": str(index), "reproduction": str(page_rep), **design,
            "answer": ans, "seconds": time.perf_counter() - t0}
