"""Self-contained HTML reports (Jinja2; figures inlined as base64 PNG) and ``ftsmc rerun``."""

from __future__ import annotations

import base64
import io
import json
import math
import os
import tempfile
from typing import Any

import numpy as np

from ftsmc import _core
from ftsmc._errors import unknown_name, unreadable_file, wrong_type
from ftsmc.summarize import (
    QUANTILES,
    check_metrics,
    column_unit,
    failure_map,
    read_rows,
    rerun_command,
    share_interval,
    summary_data,
    with_unit,
    worst_rows,
)

#: A run whose cart is stuck (static friction holding) for more of the post-event window than this is counted.
STUCK_LIMIT = 0.5


def spec_of(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The sweep spec (canonical, as a dict) recorded in a results Parquet file's schema metadata."""
    from pathlib import Path

    from ftsmc.store import describe_file

    where = Path(os.path.expanduser(os.fspath(path)))
    if not where.is_file():
        raise unreadable_file("spec", path, "no such file")
    key, _, what = describe_file(where)
    if key is None:
        raise unreadable_file("spec", path, f"{what}: it records no sweep spec")
    return dict(json.loads(key.spec))


def load_spec(spec: str) -> Any:
    """A :class:`SweepSpec` from a TOML file or a results Parquet file."""
    from ftsmc.sweeps import SweepSpec

    if str(spec).endswith(".toml"):
        return SweepSpec.from_toml(spec)
    return SweepSpec(spec_of(spec))


def _axis_names(spec: Any) -> list[str]:
    return [str(a["name"]) for a in spec.spec.get("axes", [])]


def rerun_row(spec: Any, index: int, compare: list[str] | tuple[str, ...] = ()) -> list[Any]:
    """Row ``index`` of the sweep rerun, then each law in ``compare`` at the same point on the same noise
    realisation (the same parameters and noise key; only the law differs)."""
    from ftsmc.simulation import CONTROLLERS, simulate_keyed
    from ftsmc.sweeps import rerun

    results = [rerun(spec, index)]
    engine = spec.engine
    params, _, noise_key = engine.config(int(index))
    for law in compare:
        if law not in CONTROLLERS:
            raise unknown_name("compare", law, list(CONTROLLERS), "controller")
        results.append(simulate_keyed(engine.run, law, dict(params), int(engine.seed), None, int(noise_key)))
    return results


def rerun_title(spec: Any, index: int, result: Any) -> str:
    values = ", ".join(f"{n} = {result.params[n]:.4g} {column_unit(n)}".rstrip() for n in _axis_names(spec))
    return f"row {index}: {result.run} run" + (f", {values}" if values else "")


def rerun_cli(spec_path: str, index_text: str, compare: list[str], png: str | None, csv: str | None) -> int:
    try:
        index = int(index_text)
    except ValueError:
        raise wrong_type("index", index_text, "an integer 0 <= index < n_runs") from None
    spec = load_spec(spec_path)
    results = rerun_row(spec, index, compare)
    for r in results:
        m = r.metrics
        print(f"{r.controller}: {r.message}; rms_e1_post = {m['rms_e1_post']:.4g} {column_unit('rms_e1_post')}")
    if csv:
        results[0].to_csv(csv)
        print(f"wrote {csv}")
    if png:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True, constrained_layout=True)
        for r in results:
            r.plot(ax=axes)
        fig.suptitle(rerun_title(spec, index, results[0]) + " — " + ", ".join(r.controller for r in results))
        fig.savefig(png, dpi=110)
        plt.close(fig)
        print(f"wrote {png}")
    return 0 if results[0].ok else 1


def _png_data(path: str) -> str:
    with open(path, "rb") as fh:
        return base64.b64encode(fh.read()).decode("ascii")


def figure_data(fig: Any) -> str:
    """A matplotlib figure as base64 PNG (for ``<img src="data:image/png;base64,...">``)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def render(template: str, **context: Any) -> str:
    """Render one of the package's templates (``ftsmc/templates``)."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("ftsmc", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
    )
    env.filters["num"] = lambda x: "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4g}"
    return env.get_template(template).render(**context)


def _default_maps(df: Any, spec: dict[str, Any], thresholds: list[tuple[str, str, float]]) -> list[list[str]]:
    axes = [a["name"] for a in spec.get("axes", []) if a["name"] in df.columns]
    if len(axes) < 2:
        return []
    metric = thresholds[0][0] if thresholds else "rms_e1_post"
    return [[axes[0], axes[1], metric]]


def _spec_summary(spec: dict[str, Any]) -> str:
    axes = []
    for a in spec.get("axes", []):
        kind, values = next(((k, v) for k, v in a.items() if k != "name"), ("", ""))
        axes.append(f"{a['name']} {kind} {values} {column_unit(a['name'])}".rstrip())
    laws = ", ".join(str(c if isinstance(c, str) else c.get("name", c)) for c in spec.get("controllers", []))
    return f"controllers {laws}; axes " + "; ".join(axes) if axes else f"controllers {laws}"


def report_context(
    results: str,
    thresholds: list[tuple[str, str, float]],
    maps: list[list[str]] | None = None,
    metrics: list[str] | None = None,
    worst: int = 10,
) -> dict[str, Any]:
    """Everything the sweep report shows, as plain data (the template only lays it out)."""
    df = read_rows(results)
    spec = spec_of(results)
    metrics = check_metrics(metrics)
    maps = maps if maps else _default_maps(df, spec, thresholds)
    figures = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (x, y, metric) in enumerate(maps):
            path = os.path.join(tmp, f"map{i}.png")
            failure_map(df, x, y, metric, path, thresholds=thresholds)
            figures.append(
                {"title": f"{with_unit(metric)} over {with_unit(x)} × {with_unit(y)}", "png": _png_data(path)}
            )
    how, rows = worst_rows(df, thresholds, metrics[0], worst)
    rank = thresholds[0][0] if thresholds else metrics[0]
    axes = [a["name"] for a in spec.get("axes", []) if a["name"] in df.columns]
    worst_list = [
        {
            "index": int(r["index"]),
            "controller": str(r["controller"]),
            "status": str(r["status"]),
            "axes": {a: float(r[a]) for a in axes},
            "value": float(r[rank]),
            "command": rerun_command(results, int(r["index"])),
        }
        for _, r in rows.iterrows()
    ]
    limit = float(_core.RK3_STABILITY_LIMIT)
    ratio = df["step_ratio"].to_numpy(dtype=float)
    stiff = df[np.isfinite(ratio) & (ratio > limit)]
    step_warnings = [
        {"controller": str(c), "count": len(g), "max_ratio": float(g["step_ratio"].max())}
        for c, g in stiff.groupby("controller", sort=False)
    ]
    stuck = []
    for c, g in df.groupby("controller", sort=False):
        share = g["stuck_share_post"].to_numpy(dtype=float)
        k, n = int(np.sum(share > STUCK_LIMIT)), len(g)
        lo, hi = share_interval(k, n)
        err = g["err_est_max"].to_numpy(dtype=float)
        err = err[np.isfinite(err)]
        stuck.append(
            {
                "controller": str(c),
                "k": k,
                "n": n,
                "share": k / n if n else math.nan,
                "low": lo,
                "high": hi,
                "err_q95": float(np.quantile(err, 0.95)) if err.size else math.nan,
            }
        )
    return {
        "stuck": stuck,
        "stuck_limit": STUCK_LIMIT,
        "err_unit": column_unit("err_est_max"),
        "results": os.path.basename(str(results)),
        "spec_json": json.dumps(spec, indent=2, sort_keys=True),
        "spec_run": str(spec.get("run", "")),
        "spec_summary": _spec_summary(spec),
        "runs": len(df),
        "status": {s: int((df["status"] == s).sum()) for s in ("completed", "diverged", "invalid")}
        | {str(k): int(v) for k, v in df["status"].value_counts().items()},
        "quantiles": [f"q{int(q * 100):02d}" for q in QUANTILES],
        "groups": summary_data(df, thresholds, metrics),
        "thresholds": [f"{n} {op} {v:g} {column_unit(n)}" for n, op, v in thresholds],
        "figures": figures,
        "worst_how": how,
        "worst_rank": with_unit(rank),
        "worst_axes": [with_unit(a) for a in axes],
        "worst": worst_list,
        "step_limit": limit,
        "step_warnings": step_warnings,
        "stiff_runs": len(stiff),
        "version": _core.__version__,
    }


def write_report(
    results: str,
    out: str,
    thresholds: list[tuple[str, str, float]],
    maps: list[list[str]] | None = None,
    metrics: list[str] | None = None,
) -> str:
    """Write the self-contained HTML report of the sweep in ``results`` to ``out``."""
    html = render("sweep_report.html.j2", **report_context(results, thresholds, maps, metrics))
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(html)
    return out


def _inline(text: str) -> str:
    """Escape, then ``**bold**`` and ```code``` of the reproduction's Markdown."""
    import html
    import re

    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def markdown_to_html(text: str, folder: str) -> str:
    """The subset of Markdown ``report.md`` uses (headings, pipe tables, images, paragraphs) as HTML, each image
    read from ``folder`` and inlined as base64 PNG."""
    import html
    import re

    out: list[str] = []
    para: list[str] = []
    table: list[list[str]] = []
    items: list[str] = []

    def flush() -> None:
        if items:
            out.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in items) + "</ul>")
            items.clear()
        if para:
            out.append("<p>" + " ".join(_inline(p) for p in para) + "</p>")
            para.clear()
        if table:
            out.append("<table>")
            for i, r in enumerate(table):
                tag = "th" if i == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{_inline(c.strip())}</{tag}>" for c in r) + "</tr>")
            out.append("</table>")
            table.clear()

    for line in text.splitlines():
        heading = re.match(r"(#{1,4}) (.*)", line)
        image = re.fullmatch(r"!\[([^\]]*)\]\(([^)]+)\)", line.strip())
        if heading:
            flush()
            level = len(heading.group(1))
            out.append(f"<h{level}>{_inline(heading.group(2))}</h{level}>")
        elif image:
            flush()
            alt, name = image.groups()
            data = _png_data(os.path.join(folder, name))
            out.append(f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"></figure>')
        elif re.fullmatch(r"\|[\s:|-]*-[\s:|-]*", line.strip()):
            continue  # a table's header separator, |---|---|
        elif line.startswith("|"):
            if para:
                flush()
            # Cells are split on " | ": a bare | inside a cell (Σ|Δu|, |σ|) is text, not a border.
            table.append(line.strip().removeprefix("|").removesuffix("|").strip().split(" | "))
        elif not line.strip():
            flush()
        elif line.startswith("- "):
            if para or table:
                flush()
            items.append(line[2:])
        else:
            if table or items:
                flush()
            para.append(line)
    flush()
    return "\n".join(out)


def write_markdown_report(markdown_path: str, out: str, title: str) -> str:
    """``report.md`` (and the figures beside it) as one self-contained HTML file."""
    with open(markdown_path, encoding="utf-8") as fh:
        body = markdown_to_html(fh.read(), os.path.dirname(os.path.abspath(markdown_path)))
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(render("markdown_report.html.j2", title=title, body=body, version=_core.__version__))
    return out
