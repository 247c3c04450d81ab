"""The overview of a batch: the sortable ``index.html``, ``summary.md`` and the terminal's
summary table. They read the lines of ``batch.jsonl`` (``docs/result-json.md``: one
record per finished case) and nothing else; a case that was not screened (Ctrl-C) is a
record with only ``path``, ``slug`` and ``status`` "not screened".

sigma0 is shown in the case's unit when the record carries it (``sigma0_unit`` and
``sigma0_factor``: a bundle block's sigma0 in px or um, the factor from the model's
metres, :func:`snoop.output.format.sigma0_scale`), with sigma0/prior beside it: the
one number that compares between cases of any kind.

``index.html`` is one self-contained page (CSS and script inline). A click on a column
header sorts by it, a second click reverses; ``index.html#click=time,time`` clicks the
headers named after ``#click=`` once the page has loaded (how the browser test drives
it).
"""
from __future__ import annotations

import html
import json
import math
from collections import Counter

from rich.markup import escape
from rich.table import Table

from snoop.errors import EXIT_ADJUSTMENT, EXIT_FOUND, EXIT_INPUT, EXIT_INTERNAL, EXIT_OK
from snoop.screening.result import listed

NOT_SCREENED = "not screened"
EXIT_MEANING = {EXIT_OK: "nothing found", EXIT_FOUND: "gross errors found", EXIT_INPUT: "bad input",
                EXIT_ADJUSTMENT: "adjustment failed", EXIT_INTERNAL: "internal error, time-out or worker died"}

# (name, header, numeric)
COLUMNS = [("case", "case", False), ("model", "model", False), ("n", "n", True),
           ("eliminations", "eliminations", True), ("sigma0", "final sigma0", True),
           ("ratio", "sigma0/prior", True), ("global", "global test", False), ("exit", "exit code", True), ("time", "time [s]", True),
           ("status", "status", False), ("files", "files", False)]


def _num(x, spec: str) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, spec)


def sigma0_cell(rec) -> tuple:
    """(text, value in the case's unit) of the record's final sigma0: "1.064 px" when
    the record names the unit, else the number as the model has it."""
    s = rec.get("sigma0")
    if s is None or (isinstance(s, float) and not math.isfinite(s)):
        return "-", None
    factor, unit = rec.get("sigma0_factor") or 1.0, rec.get("sigma0_unit") or ""
    return f"{factor * s:.4g}" + (f" {unit}" if unit else ""), factor * s


def sigma0_prior_ratio(rec) -> float | None:
    """The record's sigma0 a posteriori / a priori (the same in every unit), or None."""
    s, p = rec.get("sigma0"), rec.get("sigma0_prior")
    try:
        if s is None or p is None or not (math.isfinite(s) and math.isfinite(p)) or p <= 0:
            return None
    except TypeError:
        return None
    return s / p


def case_line(rec) -> str:
    """One line per finished case, as a batch prints it beside its progress bar: the
    case, what was found and its sigma0 (``dbat-sxb: 3 eliminated (manual marks in
    image 5 (marks-shift), ...); sigma0 1.064 px = 1.064 x a priori; global test
    rejected; exit 1``), or why it failed."""
    name = rec.get("case") or rec.get("path", "")
    if rec.get("status") == NOT_SCREENED:
        return f"{name}: not screened"
    if rec.get("reason"):
        return f"{rec.get('path', name)}: failed (exit {rec.get('exit_code')}): {rec['reason']}"
    elim = rec.get("eliminated") or []
    found = f"{len(elim)} eliminated ({listed(elim)})" if elim else "nothing eliminated"
    ratio = sigma0_prior_ratio(rec)
    return (f"{name}: {found}; sigma0 {sigma0_cell(rec)[0]}" + (f" = {ratio:.4g} x a priori" if ratio else "")
            + f"; global test {_global(rec)}; exit {rec.get('exit_code')}")


def _global(rec) -> str:
    passed = rec.get("global_test_passed")
    return "-" if passed is None else ("passed" if passed else "rejected")


def _status(rec) -> str:
    if rec.get("status") == NOT_SCREENED:
        return NOT_SCREENED
    if rec.get("reason"):
        return rec["reason"]
    return EXIT_MEANING.get(rec.get("exit_code"), "")


def counts(records: list) -> Counter:
    """Exit code (or "not screened") -> number of cases."""
    return Counter(NOT_SCREENED if r.get("status") == NOT_SCREENED else r.get("exit_code") for r in records)


def counts_text(records: list) -> str:
    c = counts(records)
    parts = [f"{c[k]} {EXIT_MEANING[k]} ({k})" for k in sorted(k for k in c if isinstance(k, int)) if c[k]]
    if c[NOT_SCREENED]:
        parts.append(f"{c[NOT_SCREENED]} not screened")
    return f"{len(records)} case(s): " + (", ".join(parts) or "none")


def _links(rec) -> list:
    """(label, relative href) of the case's files: report, result, figures."""
    files = rec.get("files") or []
    out = [("report", f) for f in files if f.endswith("/index.html")]
    out += [("result.json", f) for f in files if f.endswith("/result.json") and f.count("/") == 1]
    out += [(f.rsplit("/", 1)[-1][:-4], f) for f in files if f.endswith(".png")]
    return out


def _cells(rec) -> dict:
    """column name -> (text, sort key or None)."""
    elim = rec.get("eliminated") or []
    done = rec.get("status") != NOT_SCREENED
    return {
        "case": (rec.get("case") or rec.get("path", ""), None),
        "model": (rec.get("model") or "-", None),
        "n": (_num(rec.get("observations"), "d"), rec.get("observations")),
        "eliminations": (str(len(elim)) if rec.get("runs") is not None else "-",
                         len(elim) if rec.get("runs") is not None else None),
        "sigma0": sigma0_cell(rec),
        "ratio": (_num(sigma0_prior_ratio(rec), ".4g"), sigma0_prior_ratio(rec)),
        "global": (_global(rec), None),
        "exit": (str(rec["exit_code"]) if done and rec.get("exit_code") is not None else "-",
                 rec.get("exit_code") if done else None),
        "time": (_num(rec.get("seconds"), ".2f") if done else "-", rec.get("seconds") if done else None),
        "status": (_status(rec), None),
        "files": (" ".join(label for label, _ in _links(rec)), None),
    }


# -- index.html -----------------------------------------------------------------------
CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #eee; cursor: pointer; user-select: none; white-space: nowrap; }
th[aria-sort=ascending]::after { content: " \\25B2"; }
th[aria-sort=descending]::after { content: " \\25BC"; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.exit-0 td:first-child { border-left: 4px solid #2a2; }
tr.exit-1 td:first-child { border-left: 4px solid #e90; }
tr.exit-2 td:first-child, tr.exit-3 td:first-child, tr.exit-4 td:first-child { border-left: 4px solid #c22; }
tr.not-screened { color: #888; }
td.status { max-width: 40em; }
.meta { color: #555; }
"""

SCRIPT = """
(function () {
  var table = document.getElementById("cases");
  var body = table.tBodies[0];
  function key(td, numeric) {
    var v = td.getAttribute("data-sort");
    if (numeric) { return v === null || v === "" ? null : parseFloat(v); }
    return td.textContent.trim().toLowerCase();
  }
  function sortBy(th) {
    var col = th.cellIndex, numeric = th.getAttribute("data-numeric") === "1";
    var dir = th.getAttribute("aria-sort") === "ascending" ? -1 : 1;
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) { h.removeAttribute("aria-sort"); });
    th.setAttribute("aria-sort", dir === 1 ? "ascending" : "descending");
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = key(a.cells[col], numeric), y = key(b.cells[col], numeric);
      if (x === null || y === null) { return x === y ? 0 : (x === null ? 1 : -1); }   // empty cells last
      return x < y ? -dir : (x > y ? dir : 0);
    });
    rows.forEach(function (r) { body.appendChild(r); });
    table.setAttribute("data-sorted", th.getAttribute("data-col") + (dir === 1 ? "" : ":desc"));
  }
  Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th) {
    th.addEventListener("click", function () { sortBy(th); });
  });
  var m = /#click=([\\w,]+)/.exec(window.location.hash);
  if (m) {
    m[1].split(",").forEach(function (name) {
      var th = table.querySelector('th[data-col="' + name + '"]');
      if (th) { th.click(); }
    });
  }
})();
"""


def index_html(records: list, meta: dict) -> str:
    """The page (see the module doc); ``meta``: title, settings, started, seconds,
    snoop, interrupted."""
    e = html.escape
    head = "".join(f'<th data-col="{name}" data-numeric="{int(num)}">{e(label)}</th>' for name, label, num in COLUMNS)
    rows = []
    for rec in records:
        cells = _cells(rec)
        tds = []
        for name, _, numeric in COLUMNS:
            text, sort = cells[name]
            attr = f' data-sort="{e(json.dumps(sort))}"' if numeric and sort is not None else ""
            klass = "num" if numeric else name
            if name == "case":
                content = f'<a href="{e(_links(rec)[0][1])}">{e(text)}</a>' if _links(rec) else e(text)
                if rec.get("case"):                          # the name; the path below it
                    content += f'<br><small>{e(rec.get("path", ""))}</small>'
            elif name == "files":
                content = " ".join(f'<a href="{e(href)}">{e(label)}</a>' for label, href in _links(rec))
            elif name == "eliminations" and rec.get("eliminated"):
                content = f'<span title="{e(", ".join(rec["eliminated"]))}">{e(text)}</span>'
            else:
                content = e(text)
            tds.append(f'<td class="{klass}"{attr}>{content}</td>')
        status = rec.get("status")
        klass = "not-screened" if status == NOT_SCREENED else f"exit-{rec.get('exit_code')}"
        rows.append(f'<tr class="{klass}" data-slug="{e(rec.get("slug", ""))}">{"".join(tds)}</tr>')
    banner = ('<p><strong>Interrupted (Ctrl-C):</strong> the cases marked "not screened" were not finished.</p>'
              if meta.get("interrupted") else "")
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(meta.get("title", "snoop batch"))}</title>
<style>{CSS}</style></head>
<body>
<h1>{e(meta.get("title", "snoop batch"))}</h1>
{banner}
<p>{e(counts_text(records))}</p>
<p class="meta">snoop {e(str(meta.get("snoop", "")))}; started {e(str(meta.get("started", "")))}; wall time
{e(_num(meta.get("seconds"), ".1f"))} s; settings: {e(meta.get("settings", ""))}</p>
<p class="meta">Click a column header to sort by it, again to reverse. Each case's numbers are in its
<code>result.json</code> (schema snoop.result/1); <code>batch.jsonl</code> has one line per case.</p>
<table id="cases"><thead><tr>{head}</tr></thead>
<tbody>
{chr(10).join(rows)}
</tbody></table>
<script>{SCRIPT}</script>
</body></html>
"""


# -- summary.md -----------------------------------------------------------------------
def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def summary_markdown(records: list, meta: dict) -> str:
    out = [f"# {meta.get('title', 'snoop batch')}", ""]
    if meta.get("interrupted"):
        out += ["**Interrupted (Ctrl-C):** the cases marked *not screened* were not finished.", ""]
    out += [counts_text(records) + ".", "",
            f"snoop {meta.get('snoop', '')}; started {meta.get('started', '')}; wall time "
            f"{_num(meta.get('seconds'), '.1f')} s; settings: {meta.get('settings', '')}", ""]
    names = [n for n, _, _ in COLUMNS if n not in ("status", "files")]
    out += ["| " + " | ".join(label for n, label, _ in COLUMNS if n in names) + " |",
            "|" + "|".join("---:" if num else "---" for n, _, num in COLUMNS if n in names) + "|"]
    for rec in records:
        cells = _cells(rec)
        row = []
        for n in names:
            text = cells[n][0]
            if n == "case" and _links(rec):
                text = f"[{_md(text)}]({_links(rec)[0][1]})"
            row.append(_md(text) if not text.startswith("[") else text)
        out.append("| " + " | ".join(row) + " |")
    bad = [r for r in records if r.get("reason") or r.get("status") == NOT_SCREENED]
    if bad:
        out += ["", "## Not screened or failed", ""]
        out += [f"- `{r.get('path', '')}`: {_status(r)}" for r in bad]
    return "\n".join(out) + "\n"


# -- terminal -----------------------------------------------------------------------
def summary_table(records: list) -> Table:
    """The terminal's "screening summary" of several cases (the final sigma0 with
    sigma0/prior beside it in one column: "1.064 px (1.064 x prior)")."""
    t = Table(title="screening summary")
    for col in ("case", "runs", "eliminated", "final sigma0", "global test", "exit", "time [s]"):
        # paths and reasons are folded, never cut: the file a reason names must show
        t.add_column(escape(col), justify="right" if col in ("runs", "final sigma0", "exit", "time [s]") else "left",
                     overflow="fold")
    for r in records:
        path = escape(r.get("path", ""))
        if r.get("status") == NOT_SCREENED:
            t.add_row(path, "-", "[dim]not screened[/dim]", "-", "-", "-", "-")
        elif r.get("reason"):
            t.add_row(path, "-", f"[red]{escape(r['reason'])}[/red]", "-", "-", str(r["exit_code"]),
                      _num(r.get("seconds"), ".2f"))
        else:
            ratio = sigma0_prior_ratio(r)
            t.add_row(escape(r.get("case") or r.get("path", "")), str(r.get("runs")),
                      escape(listed(r.get("eliminated") or []) or "none"),
                      escape(sigma0_cell(r)[0] + (f" ({ratio:.4g} x prior)" if ratio is not None else "")),
                      _global(r), str(r["exit_code"]), _num(r.get("seconds"), ".2f"))
    return t
