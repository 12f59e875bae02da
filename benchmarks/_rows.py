"""Printing a benchmark's measured rows (what, value, unit, ratio to its baseline) as a
markdown table (``--markdown``, for reports/benchmarks.md) or aligned text."""


def print_rows(rows, ratio_header: str, markdown: bool, width: int = 60) -> None:
    """``rows``: (what, value, unit, ratio) tuples; ``ratio_header``: the ratio column's
    title in the markdown table."""
    if markdown:
        print(f"| what | value | unit | {ratio_header} |")
        print("|---|---:|---|---:|")
        for what, value, unit, ratio in rows:
            print(f"| {what} | {value:.3g} | {unit} | {ratio:.3g} |")
        return
    for what, value, unit, ratio in rows:
        print(f"{what:<{width}} {value:10.3g} {unit:<12} ratio {ratio:.3g}")
