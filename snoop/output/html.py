"""The report of one screening: a self-contained HTML page and its Markdown twin.

:func:`write_report` writes, in ``out_dir/<case name>/``:

``index.html``   one file, CSS inline, figures embedded as base64 PNG (a bundle block's
                 plan as inline SVG): opens anywhere
``report.md``    the same content in Markdown; its figures are the files beside it
``*.png``, ``block-plan.svg``  the figures
``listings.txt`` the model's own listing of every run (PAT-M 4 for a planar block, Gama's
                 conventions for a network; a bundle block has none) and its full
                 modern listing
``result.json``  the screening result (schema snoop.result/1): the report's numbers

Content: summary (verdict, key figures), figures (the block overview of the first and
the clean run, or the plan of a bundle block; sigma0 per run, distribution of w), the
model's own sections, the elimination history and re-tests
(:mod:`snoop.output.history`), the comparison with a manual Fehlersuche when a log is
given (:mod:`snoop.output.compare`), and per run the model's own listing (the PAT-M
listing of a planar block, :mod:`snoop.output.patm`) with the worst observations of
the modern listing. What is model-specific comes from the model's presenter
(:mod:`snoop.output.presenter`): a model without a per-run listing or overview figure
gets summary, history, sigma0 and w figures and the modern listing.
"""
from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path

from rich.text import Text

from snoop.io.manual import ManualLog, read_manual_log
from snoop.output.compare import Comparison, Tab, compare, comparison_tables, run_views
from snoop.output.history import (SCALAR, ambiguity_lines, elimination_table, history_table, hypothesis_table,
                                  not_checkable_table, retest_table)
from snoop.numbers import sigma0_ratio, sigma0_text
from snoop.output.format import display_scale_of, fmt_with_sigma, sigma0_scale
from snoop.output.json import screening_document, write_json
from snoop.output.patm import modern_listing, modern_rows
from snoop.output.presenter import Presenter, SvgFigure
from snoop.statistics import normal_critical


# -- blocks ----------------------------------------------------------------------------
@dataclass
class Figure_:
    name: str             # file name of the PNG
    png: bytes
    caption: str


@dataclass
class Section:
    title: str
    blocks: list = field(default_factory=list)   # str (paragraph), Tab, Figure_, ("pre", text), ("details", summary, [blocks])
    anchor: str = ""


def tab_from_rich(table) -> Tab:
    """A rich Table (e.g. from snoop.report.history) as a plain Tab."""
    def plain(x):
        if isinstance(x, str):
            try:
                return Text.from_markup(x).plain
            except Exception:
                return x
        if isinstance(x, Text):
            return x.plain
        return str(x)

    cols = [[plain(c) for c in col.cells] for col in table.columns]
    rows = [list(r) for r in zip(*cols)] if cols else []
    return Tab(plain(table.title) if table.title else "", [plain(c.header) for c in table.columns], rows)


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-") or "case"


def _fmt(x, d=4):
    try:
        return f"{x:.{d}g}"
    except (TypeError, ValueError):
        return str(x)


# -- content ---------------------------------------------------------------------------
def kept_out_text(sr, e) -> str:
    """One kept-out unit: its action and run, the clean re-test's estimated error (a
    hypothesis: its dominant parameter's estimate in its display unit), its r."""
    rt = next((r for r in sr.retests if r.elimination is e), None)
    text = f"{e.label} ({e.action} after run {e.run}"
    h, u = e.hypothesis, None if rt is None else rt.unit
    if h is not None:
        if u is not None and u.estimate is not None:
            k, unit = h.display
            j = list(h.parameters).index(u.dominant) if u.dominant in h.parameters else 0
            text += (f"; estimated error {fmt_with_sigma(k * u.estimate[j], k * u.estimate_sigma[j])} {unit} "
                     f"in {h.parameters[j]} (clean re-test)")
        return text + f"; r {h.redundancy_number:.2f})"
    if rt is not None and rt.nabla is not None:
        k, unit = display_scale_of(sr.final_model, e.kind)        # um or px for image points, mm for a network
        where = "" if rt.unit.dominant in ("", SCALAR) else f" in {rt.unit.dominant}"     # a distance: no "in l"
        text += f"; estimated error {k * rt.nabla:.3f}{' ' + unit if unit else ''}{where} (clean re-test)"
    return text + f"; r {e.redundancy_number:.2f})"


def build_sections(sr, presenter: Presenter, log: ManualLog | None = None,
                   worst: int = 30) -> tuple[list, str, Comparison | None]:
    """The report's sections, the listings text, and the comparison (or None). Reads the
    runs kept by the screening (``keep_runs``); every run's view is built once."""
    views = run_views(sr, presenter)
    cmp = compare(sr, log, presenter, views) if log is not None else None
    scale = sigma0_scale(sr.final_model)             # sigma0 in the case's unit (a bundle: px or um)
    sections = [_summary_section(sr, cmp, scale), _figures_section(sr, presenter, views, scale)]
    # the model's own sections (a bundle block: the images with their residuals, the camera)
    for ms in presenter.report_sections(sr):
        sections.append(Section(ms.title, [_model_block(b) for b in ms.blocks], ms.anchor))
    # [LEAD] error hypotheses beyond single observations: the records of
    # ScreeningResult.hypotheses (when the screening provides them), listed as they come
    hyp = hypotheses_section(sr)
    if hyp is not None:
        sections.append(hyp)
    sections.append(_history_section(sr))
    if cmp is not None:
        sections.append(_comparison_section(cmp, log))
    listings, text = _listings_section(sr, presenter, views, scale, worst)
    sections.append(listings)
    return sections, text, cmp


def _summary_section(sr, cmp: Comparison | None, scale) -> Section:
    """The verdict and the key figures."""
    fin = sr.runs[-1]
    ratio = sigma0_ratio(fin.sigma0, sr.final_result.sigma0_prior)
    s = Section("Summary", anchor="summary")
    s.blocks.append(("verdict", sr.verdict(), bool(sr.kept_out) or not fin.global_test["passed"]))
    if cmp is not None:
        s.blocks.append(("verdict", "Comparison with the manual Fehlersuche: " + cmp.verdict,
                         bool(cmp.manual_only or cmp.auto_only)))
    key = Tab("key figures", ["", "value"], [
        ["case", f"{sr.case_name} ({sr.model_type})"],
        ["description", sr.initial_case.description or "-"],
        ["strategy / test / unit", f"{sr.settings.strategy} / {sr.settings.test} / {sr.settings.unit}"],
        ["alpha0 / power / family-wise", f"{sr.settings.alpha0:g} / {sr.settings.power:g} / "
                                         f"{sr.settings.familywise if sr.settings.familywise else 'off'}"],
        ["adjustment runs", str(len(sr.runs))],
        ["sigma0 a priori", sigma0_text(sr.final_result.sigma0_prior, scale)],
        ["sigma0 first run / final run",
         f"{sigma0_text(sr.runs[0].sigma0, scale)} / {sigma0_text(fin.sigma0, scale)}"],
        *([["sigma0 / a priori (final run)", f"{ratio:.4g}"]] if scale[1] and ratio is not None else []),
        ["observations / unknowns / redundancy (final)", f"{fin.n} / {fin.u} / {fin.redundancy}"],
        ["global test (final)", f"{fin.global_test['statistic']:.1f} {'<=' if fin.global_test['passed'] else '>'} "
                                f"{fin.global_test['critical']:.1f}: "
                                f"{'passed' if fin.global_test['passed'] else 'REJECTED'}"],
        ["eliminated (kept out)", "; ".join(kept_out_text(sr, e) for e in sr.kept_out) or "none"],
        ["not checkable in the final run (r below the minimum)", str(len(fin.not_checkable))],
    ])
    s.blocks.append(key)
    for w in sr.warnings:
        s.blocks.append(f"warning: {w}")
    if len(sr.final_result.parts) > 1:
        s.blocks.append(f"The block falls into {len(sr.final_result.parts)} unconnected parts, adjusted and tested "
                        f"separately.")
    return s


def _figures_section(sr, presenter: Presenter, views: list, scale) -> Section:
    """The overviews of the first and the clean run, the model's plan, sigma0 per run,
    the distribution of w and the model's own figures."""
    from snoop.output import figures   # matplotlib: the optional extra "report"

    fin = sr.runs[-1]
    f = Section("Figures", anchor="figures")
    first = sr.runs[0]
    for rec, view, title in ((first, views[0], f"run 1: residuals before any elimination, sigma0 "
                                               f"{sigma0_text(first.sigma0, scale, '.3g')}"),
                             (fin, views[-1], f"run {fin.run} (clean): residuals after the eliminations, "
                                              f"sigma0 {sigma0_text(fin.sigma0, scale, '.3g')}")):
        if rec is first and len(sr.runs) == 1 and rec is fin:
            title = f"run 1: residuals, sigma0 {sigma0_text(rec.sigma0, scale, '.3g')}"
        marks = rec.eliminated if rec is not fin else sr.kept_out
        fig = presenter.overview(rec.model, rec.result, f"{sr.case_name}, {title}", view.flagged, marks,
                                 sr.settings, rec.alpha)
        if fig is not None:
            f.blocks.append(Figure_(f"overview-run{rec.run}.png", figures.png_bytes(fig),
                                    presenter.overview_caption(title, rec is fin, sr.settings, rec.alpha)))
        if rec is fin:
            break
    plan = presenter.plan(sr)
    if plan is not None:
        f.blocks.append(plan)
    if not f.blocks:
        f.blocks.append("No block overview: this model type has no overview figure yet.")
    f.blocks.append(Figure_("sigma0.png", figures.png_bytes(figures.sigma0_plot(sr)),
                            "sigma0 of every adjustment run, log scale, against the a priori sigma0."))
    f.blocks.append(Figure_("w.png", figures.png_bytes(figures.w_histogram(sr)),
                            "Distribution of Baarda's w (active observations with r above the minimum) in the "
                            "final run, and run 1's, against N(0, 1); dashed: the final run's critical value."))
    for name, fig, caption in presenter.figures(sr.final_model, sr.final_result):
        f.blocks.append(Figure_(name, figures.png_bytes(fig), caption))
    return f


def _history_section(sr) -> Section:
    """The runs, the eliminations, their re-tests, the hypotheses accommodated, the
    ambiguities and what could not be checked."""
    h = Section("Elimination history", anchor="history")
    h.blocks.append(tab_from_rich(history_table(sr)))
    if sr.eliminations:
        h.blocks.append(tab_from_rich(elimination_table(sr)))
    if sr.retests:
        h.blocks.append("After the loop every eliminated observation is tested again against the clean "
                        "solution (leave one out); its estimated error is the discrepancy.")
        h.blocks.append(tab_from_rich(retest_table(sr)))
    ht = hypothesis_table(sr)
    if ht is not None:
        h.blocks.append("Systematic errors: a hypothesis that explains more than any single observation "
                        "(its test against its dimension's critical value) is accommodated: its parameters "
                        "join the model instead of its observations being removed one by one.")
        h.blocks.append(tab_from_rich(ht))
    for line in ambiguity_lines(sr):
        h.blocks.append(f"ambiguous: {line}")
    nc = not_checkable_table(sr)
    if nc is not None:
        h.blocks.append(tab_from_rich(nc))
    return h


def _comparison_section(cmp: Comparison, log: ManualLog) -> Section:
    c = Section("Comparison with the manual Fehlersuche", anchor="comparison")
    c.blocks.append(f"Manual log: {log.title or log.path}" + (f" ({log.source})" if log.source else ""))
    for note in cmp.notes:
        c.blocks.append("Note: " + note)
    c.blocks.extend(comparison_tables(cmp))
    c.blocks.append(("verdict", cmp.verdict, bool(cmp.manual_only or cmp.auto_only)))
    return c


def _listings_section(sr, presenter: Presenter, views: list, scale, worst: int) -> tuple[Section, str]:
    """Per run the model's listing and the ``worst`` observations by |w|; and the text
    of listings.txt (every run's listing and every observation)."""
    li = Section("Listings per run", anchor="listings")
    what = presenter.run_listing_text()           # the model's own listing per run, when it has one
    li.blocks.append(f"{what}, then the observations with the largest |w| (all of them in listings.txt)." if what
                     else "Per adjustment run, the observations with the largest |w| (all of them in listings.txt).")
    text_all = []
    bm = sr.settings.bmethod()
    for rec, view in zip(sr.runs, views):
        crit = normal_critical(rec.alpha)
        rows = modern_rows(rec.result, bm, rec.alpha, sr.settings.min_redundancy, rec.eliminated, "worst")
        blocks = []
        if view.listing is not None:
            blocks.append(("pre", view.listing))
            text_all.append(view.listing)
        head = f"run {rec.run}: sigma0 {sigma0_text(rec.sigma0, scale)}" + (
            "; eliminated after it: " + ", ".join(e.label for e in rec.eliminated) if rec.eliminated else "")
        blocks.append(f"Modern listing, worst {min(worst, len(rows))} by |w| (critical {crit:.2f} at the "
                      f"run's per-test level {rec.alpha:.2g}):")
        blocks.append(("pre", modern_listing(rows[:worst], crit)))
        full = modern_rows(rec.result, bm, rec.alpha, sr.settings.min_redundancy, rec.eliminated, "file")
        text_all.append(f"{sr.case_name}: modern listing of run {rec.run}\n" + modern_listing(full, crit))
        li.blocks.append(("details", head, blocks, rec.run == 1))
    return li, "\n\n".join(text_all)


def _model_block(b):
    """A presenter's block (snoop.output.presenter.ReportSection) as a report block."""
    if isinstance(b, tuple) and b and b[0] == "table":
        return Tab(b[1], list(b[2]), [[str(c) for c in row] for row in b[3]])
    if isinstance(b, tuple) and b and b[0] == "figure":
        return Figure_(b[1], b[2], b[3])
    return b


def _record_fields(rec) -> dict:
    if is_dataclass(rec) and not isinstance(rec, type):
        return {f.name: getattr(rec, f.name) for f in fields(rec)}
    if isinstance(rec, dict):
        return dict(rec)
    return {"hypothesis": str(rec)}


def hypotheses_section(sr) -> Section | None:
    """[LEAD] hook: the error hypotheses that the screening tested beyond single
    observations (a control point as a whole, a shift of an image or of one class of
    marks in an image, ...), from ``sr.hypotheses`` when that attribute exists: one row
    per record with its fields; the chosen one (a true ``chosen`` or ``selected``
    field) is named first. None when there are no records."""
    records = list(getattr(sr, "hypotheses", None) or [])
    if not records:
        return None
    rows = [_record_fields(r) for r in records]
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    chosen = [r for r in rows if r.get("chosen") or r.get("selected")]
    sec = Section("Error hypotheses", anchor="hypotheses")
    if chosen:
        c = chosen[0]
        sec.blocks.append(("verdict", "chosen: " + str(c.get("label") or c.get("description") or c.get("hypothesis")
                                                       or c), True))
    sec.blocks.append(Tab("hypotheses tested beyond single observations", keys,
                          [[_fmt(r.get(k, "")) if isinstance(r.get(k), float) else str(r.get(k, "")) for k in keys]
                           for r in rows]))
    return sec


# -- rendering ---------------------------------------------------------------------------
CSS = """
body{font-family:-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:0;color:#1d2733;background:#f6f7f9}
main{max-width:1180px;margin:0 auto;padding:18px 28px 60px;background:#fff}
h1{font-size:1.5em;margin:.4em 0 .2em} h2{font-size:1.2em;border-bottom:2px solid #d8dee6;padding-bottom:3px;margin-top:1.8em}
nav a{margin-right:1em;color:#1f5fa8;text-decoration:none} .muted{color:#6b7785}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.86em}
caption{text-align:left;font-weight:600;padding:3px 0;color:#33414f}
th,td{border:1px solid #d8dee6;padding:3px 7px;vertical-align:top;text-align:left}
th{background:#eef2f6} tr:nth-child(even) td{background:#fafbfc}
pre{background:#fbfbf8;border:1px solid #e3e3dc;padding:8px 10px;font-size:12px;line-height:1.3;overflow-x:auto}
figure{margin:1em 0} figure img,figure svg{max-width:100%;height:auto;border:1px solid #e3e6ea}
figcaption{font-size:.85em;color:#4a5663}
.verdict{padding:8px 12px;border-left:5px solid #2e8b57;background:#eef8f1;margin:.6em 0}
.verdict.warn{border-color:#c0392b;background:#fbeeee}
details{margin:.5em 0} summary{cursor:pointer;font-weight:600}
"""

# writes a marker into the DOM once the page and its images have loaded: how many
# images there are and how many decoded with a non-zero size; where the inline SVG
# figures (the block plan), their drawing areas and their marked eliminations are drawn,
# in page pixels "x,y,width,height" (checked by the tests against a screenshot)
CHECK_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  function box(el) {
    var r = el.getBoundingClientRect();
    return [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height].map(Math.round).join(',');
  }
  var svgs = Array.prototype.slice.call(document.querySelectorAll('figure svg'));
  var marks = Array.prototype.slice.call(document.querySelectorAll('figure svg .eliminated'));
  var frames = Array.prototype.slice.call(document.querySelectorAll('figure svg .frame'));
  var m = document.createElement('div');
  m.id = 'render-check';
  m.setAttribute('data-images', imgs.length);
  m.setAttribute('data-ok', ok.length);
  m.setAttribute('data-widths', ok.map(function (i) { return i.naturalWidth; }).join(','));
  m.setAttribute('data-svgs', svgs.map(function (s) { return (s.id || '-') + ':' + box(s); }).join(';'));
  m.setAttribute('data-marks', marks.map(box).join(';'));
  m.setAttribute('data-frames', frames.map(box).join(';'));
  m.style.display = 'none';
  document.body.appendChild(m);
});
"""


def _html_table(tab: Tab) -> str:
    e = html.escape
    out = ["<table>"]
    if tab.title:
        out.append(f"<caption>{e(tab.title)}</caption>")
    out.append("<tr>" + "".join(f"<th>{e(h)}</th>" for h in tab.headers) + "</tr>")
    for row in tab.rows:
        out.append("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in row) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _html_block(b) -> str:
    e = html.escape
    if isinstance(b, str):
        return f"<p>{e(b)}</p>"
    if isinstance(b, Tab):
        return _html_table(b)
    if isinstance(b, Figure_):
        data = base64.b64encode(b.png).decode("ascii")
        return (f'<figure><img alt="{e(b.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{e(b.caption)}</figcaption></figure>")
    if isinstance(b, SvgFigure):           # inline: the page stays one file
        return f'<figure class="svg">{b.svg}<figcaption>{e(b.caption)}</figcaption></figure>'
    kind = b[0]
    if kind == "pre":
        return f"<pre>{e(b[1])}</pre>"
    if kind == "verdict":
        return f'<div class="verdict{" warn" if b[2] else ""}">{e(b[1])}</div>'
    if kind == "details":
        inner = "\n".join(_html_block(x) for x in b[2])
        return f"<details{' open' if len(b) > 3 and b[3] else ''}><summary>{e(b[1])}</summary>\n{inner}\n</details>"
    raise ValueError(f"unknown block {kind!r}")


def render_html(sr, sections) -> str:
    e = html.escape
    nav = " ".join(f'<a href="#{s.anchor}">{e(s.title)}</a>' for s in sections)
    body = []
    for s in sections:
        body.append(f'<section id="{s.anchor}"><h2>{e(s.title)}</h2>')
        body.extend(_html_block(b) for b in s.blocks)
        body.append("</section>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>snoop report: {e(sr.case_name)}</title><style>{CSS}</style></head>\n<body><main>\n"
            f"<h1>snoop report: {e(sr.case_name)}</h1>\n"
            f"<p class=\"muted\">Automatic Fehlersuche (data snooping) of a {e(sr.model_type)} adjustment. "
            f"The numbers are those of result.json beside this page.</p>\n<nav>{nav}</nav>\n"
            + "\n".join(body) + f"\n</main>\n<script>{CHECK_SCRIPT}</script>\n</body></html>\n")


def _md_cell(x) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def _md_table(tab: Tab) -> str:
    out = []
    if tab.title:
        out.append(f"**{tab.title}**\n")
    out.append("| " + " | ".join(_md_cell(h) or " " for h in tab.headers) + " |")
    out.append("|" + "|".join("---" for _ in tab.headers) + "|")
    for row in tab.rows:
        out.append("| " + " | ".join(_md_cell(c) for c in row) + " |")
    return "\n".join(out)


def _md_block(b) -> str:
    if isinstance(b, str):
        return b
    if isinstance(b, Tab):
        return _md_table(b)
    if isinstance(b, (Figure_, SvgFigure)):
        return f"![{b.caption}]({b.name})\n\n*{b.caption}*"
    kind = b[0]
    if kind == "pre":
        return "```\n" + b[1].rstrip("\n") + "\n```"
    if kind == "verdict":
        return f"> **{b[1]}**"
    if kind == "details":
        return f"### {b[1]}\n\n" + "\n\n".join(_md_block(x) for x in b[2])
    raise ValueError(f"unknown block {kind!r}")


def render_markdown(sr, sections) -> str:
    out = [f"# snoop report: {sr.case_name}", "",
           f"Automatic Fehlersuche (data snooping) of a {sr.model_type} adjustment. The numbers are those of "
           f"`result.json` beside this file; `index.html` is the same report in one self-contained page.", ""]
    for s in sections:
        out += [f"## {s.title}", ""]
        for b in s.blocks:
            out += [_md_block(b), ""]
    return "\n".join(out)


def write_report(sr, out_dir, presenter: Presenter | None = None, manual=None, worst: int = 30) -> Path:
    """Write the report of ``sr`` into ``out_dir/<case>/``; returns the HTML file.

    ``presenter``: the model's (``snoop.registry.presenter_for``); ``manual``: a manual
    log (path or :class:`ManualLog`) to compare with, or None. The screening must have
    kept its runs (``ScreenSettings(keep_runs=True)``)."""
    presenter = presenter or Presenter()
    log = manual if isinstance(manual, ManualLog) or manual is None else read_manual_log(manual)
    sections, listings, _ = build_sections(sr, presenter, log, worst)
    d = Path(out_dir) / _slug(sr.case_name)
    d.mkdir(parents=True, exist_ok=True)
    for s in sections:
        for b in s.blocks:
            if isinstance(b, Figure_):
                (d / b.name).write_bytes(b.png)
            elif isinstance(b, SvgFigure):
                (d / b.name).write_text(b.svg, encoding="utf-8")
    (d / "report.md").write_text(render_markdown(sr, sections), encoding="utf-8")
    (d / "listings.txt").write_text(listings, encoding="utf-8")
    write_json(screening_document(sr, presenter, columns=True), d / "result.json")
    page = d / "index.html"
    page.write_text(render_html(sr, sections), encoding="utf-8")
    return page
