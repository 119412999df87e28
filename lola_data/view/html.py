"""`lola-data mix --html REPORT.html`: the mix report as one self-contained page.

Everything is inline (images as data URIs, the charts as SVG, the style and the one script),
so the page opens from a mail attachment or an air-gapped cluster with no network. It shows
target vs realized percentages as a chart and a table, the fill audit, the frame-filter table
and, per dataset, a strip of its first samples in the run: the view slots, the history with
each frame's offset in seconds, the instruction, and the normalized action chunk as a plot.

Every number on the page carries the JSON report's value in a `data-value` attribute beside
the rounded text a person reads, so a test (tests/test_view_html.py) can hold the page to the
report. The script only checks that every inline image decoded, and says so in the console:
a page whose pictures are broken fails loudly instead of showing empty boxes.
"""

from __future__ import annotations

from html import escape
from pathlib import Path

from lola_data.store.atomic import atomic_write
from lola_data.stream.loader import StreamPlan
from lola_data.view.samples import Shown, shown_samples

SAMPLES_PER_DATASET = 3

_STYLE = """
body{font:13px system-ui,sans-serif;margin:16px;color:#222;background:#fff}
h1{font-size:18px}h2{font-size:15px;margin-top:22px;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:6px 0}td,th{border:1px solid #ddd;padding:2px 6px;text-align:right}
td:first-child,th:first-child{text-align:left}.missing{color:#999}
.sample{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start;margin:8px 0;padding:6px;border:1px solid #eee}
.views{display:flex;gap:4px}.tile{text-align:center;font-size:10px}.tile img{display:block}
.nocam{width:112px;height:112px;background:#969696;color:#fff;display:flex;align-items:center;justify-content:center}
.history{display:grid;grid-template-columns:repeat(13,58px);gap:2px;font-size:9px}
.history .pad img{opacity:.35}.history .pad{color:#c00}.meta{font-size:11px;max-width:260px}
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var bad = Array.prototype.filter.call(document.images, function (i) { return !i.complete || i.naturalWidth === 0; });
  if (bad.length) { console.error('lola-data report: ' + bad.length + ' images failed to decode'); }
  document.body.setAttribute('data-images-ok', bad.length ? 'false' : 'true');
});
"""


def _num(value: float, text: str, **attrs: str) -> str:
    extra = "".join(f' data-{k}="{escape(str(v))}"' for k, v in attrs.items())
    return f'<td data-value="{value!r}"{extra}>{escape(text)}</td>'


def _bars_svg(report: dict) -> str:
    rows = report["datasets"]
    top = max([d["target_fraction"] for d in rows] + [d["fraction"] for d in rows] + [0.01]) * 100 * 1.15
    bar_w, label_w, row_h = 420, 230, 30
    height = row_h * len(rows) + 30
    out = [f'<svg id="fractions" width="{label_w + bar_w + 70}" height="{height}" '
           f'xmlns="http://www.w3.org/2000/svg" role="img" aria-label="target vs realized percent">']
    for k, d in enumerate(rows):
        y = 10 + k * row_h
        name = d["name"] + ("" if d["present"] else " (missing)")
        out.append(f'<text x="0" y="{y + 15}" font-size="11">{escape(name)}</text>')
        for j, (key, color) in enumerate((("target_fraction", "#8da0cb"), ("fraction", "#fc8d62"))):
            pct = d[key] * 100
            w = pct / top * bar_w
            out.append(f'<rect class="bar" data-dataset="{escape(d["name"])}" data-field="{key}" '
                       f'data-value="{d[key]!r}" x="{label_w}" y="{y + j * 11}" width="{w:.2f}" height="10" '
                       f'fill="{color}"/><text x="{label_w + w + 3:.2f}" y="{y + j * 11 + 9}" font-size="9">'
                       f'{pct:.2f}%</text>')
    out.append(f'<rect x="{label_w}" y="{height - 14}" width="10" height="10" fill="#8da0cb"/>'
               f'<text x="{label_w + 14}" y="{height - 5}" font-size="10">target %</text>'
               f'<rect x="{label_w + 80}" y="{height - 14}" width="10" height="10" fill="#fc8d62"/>'
               f'<text x="{label_w + 94}" y="{height - 5}" font-size="10">realized %</text></svg>')
    return "".join(out)


def _fractions_table(report: dict) -> str:
    out = ['<table id="datasets"><tr><th>dataset</th><th>paper weight</th><th>target</th><th>count</th>'
           '<th>realized</th><th>episodes</th><th>frames</th></tr>']
    for d in report["datasets"]:
        name = escape(d["name"])
        cls = "" if d["present"] else ' class="missing"'
        out.append(f'<tr{cls} data-dataset="{name}"><td>{name}{"" if d["present"] else " (missing)"}</td>'
                   + _num(d["paper_weight"], f"{d['paper_weight']:g}", field="paper_weight")
                   + _num(d["target_fraction"], f"{d['target_fraction']:.3%}", field="target_fraction")
                   + _num(d["count"], str(d["count"]), field="count")
                   + _num(d["fraction"], f"{d['fraction']:.3%}", field="fraction")
                   + _num(d["episodes"], str(d["episodes"]), field="episodes")
                   + _num(d["frames"], str(d["frames"]), field="frames") + "</tr>")
    return "".join(out) + "</table>"


def _fill_table(report: dict) -> str:
    rows = report.get("fill")
    if not rows:
        return "<p>No fill audit: the run did not assemble samples (<code>--index-only</code>).</p>"
    slots = list(rows[0]["views_filled"])
    head = "".join(f"<th>{escape(s)} filled</th>" for s in slots)
    out = [f'<table id="fill"><tr><th>dataset</th><th>samples</th>{head}<th>history real</th>'
           '<th>distinct history frames</th><th>state dims</th><th>action dims</th><th>action steps real</th>'
           '<th>empty instructions</th><th>NaN/inf masked</th></tr>']
    for r in rows:
        cells = [_num(r["samples"], str(r["samples"]), field="samples")]
        cells += [_num(r["views_filled"][s], f"{r['views_filled'][s]:.0%}", field=f"views_filled.{s}") for s in slots]
        cells += [_num(r["history_real_fraction"], f"{r['history_real_fraction']:.0%}", field="history_real_fraction"),
                  _num(r["history_distinct_mean"], f"{r['history_distinct_mean']:.1f}", field="history_distinct_mean"),
                  _num(r["state_dims"], str(r["state_dims"]), field="state_dims"),
                  _num(r["action_dims"], str(r["action_dims"]), field="action_dims"),
                  _num(r["action_steps_real_fraction"], f"{r['action_steps_real_fraction']:.0%}",
                       field="action_steps_real_fraction"),
                  _num(r["empty_instructions"], str(r["empty_instructions"]), field="empty_instructions"),
                  _num(r["non_finite"], str(r["non_finite"]), field="non_finite")]
        out.append(f'<tr data-dataset="{escape(r["dataset"])}"><td>{escape(r["dataset"])}</td>{"".join(cells)}</tr>')
    return "".join(out) + "</table>"


def _filter_table(report: dict) -> str:
    filters = report.get("filters") or {}
    if not filters:
        return '<p id="no-filters">This spec has no frame filters: every frame may anchor a sample.</p>'
    out = ['<table id="filters"><tr><th>dataset</th><th>anchors</th><th>kept</th><th>filter</th>'
           '<th>frames removed</th></tr>']
    for name, f in filters.items():
        removed = f["removed"] or [{"filter": "(none removed)", "frames": 0}]
        for k, r in enumerate(removed):
            lead = (f'<td>{escape(name)}</td>' + _num(f["anchors"], str(f["anchors"]), field="anchors")
                    + _num(f["kept"], str(f["kept"]), field="kept")) if k == 0 else "<td></td><td></td><td></td>"
            out.append(f'<tr data-dataset="{escape(name)}">{lead}<td>{escape(r["filter"])}</td>'
                       + _num(r["frames"], str(r["frames"]), field="removed", filter=r["filter"]) + "</tr>")
    return "".join(out) + "</table>"


def _sample_html(s: Shown) -> str:
    views = "".join(f'<div class="tile">{escape(slot)}' + (f'<img src="{uri}" width="112" height="112" alt="{escape(slot)}">'
                    if uri else '<div class="nocam">no camera</div>') + "</div>" for slot, uri in s.views)
    hist = "".join(f'<div class="{"real" if ok else "pad"}"><img src="{uri}" width="56" height="56" alt="history">'
                   f'{"%+.2fs" % dt if ok else "pad"}</div>' for dt, ok, uri in s.history)
    return (f'<div class="sample" data-global-index="{s.global_index}"><div class="meta"><b>episode {s.episode} '
            f'frame {s.frame}</b> (sample {s.global_index})<br>instruction: <q>{escape(s.instruction)}</q><br>'
            f'{s.actions_svg}</div><div class="views">{views}</div><div class="history">{hist}</div></div>')


def render_html(report: dict, samples: dict[str, list[Shown]]) -> str:
    dev = report["max_running_deviation"]
    dev_text = "n/a (less than one batch)" if dev is None else f"{dev:.2f} samples"
    strips = "".join(f'<section class="dataset" data-dataset="{escape(name)}"><h3>{escape(name)}</h3>'
                     + "".join(_sample_html(s) for s in shown) + "</section>" for name, shown in samples.items())
    title = f"lola-data mix: {Path(report['spec']).name}"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title><style>{_STYLE}</style></head>
<body><h1>{escape(title)}</h1>
<p id="summary" data-samples="{report['samples']}" data-seed="{report['seed']}" data-batch-size="{report['batch_size']}">
{report['samples']} samples ({'assembled' if report['assembled'] else 'index only'}), global batch
{report['batch_size']}, seed {report['seed']}, rank {report['rank']} of {report['world_size']}, from step
{report['start_step']}; max running deviation from the targets: <span id="deviation">{escape(dev_text)}</span>.
Store: <code>{escape(report['store'])}</code>, spec fingerprint <code>{escape(report['spec_fingerprint'])}</code>.</p>
<h2>Target vs realized</h2>{_bars_svg(report)}{_fractions_table(report)}
<h2>Fill audit</h2><p>Per dataset, what the samples the model was fed really held (from the batches' masks).</p>
{_fill_table(report)}
<h2>Frame filters</h2>{_filter_table(report)}
<h2>Samples</h2><p>Per dataset, its first {SAMPLES_PER_DATASET} samples in this run, as the stream assembled them:
the view slots ("no camera": the slot is masked, the model sees zeros), the history oldest first with each frame's
offset from the anchor in seconds ("pad": before the episode start, the first frame repeated and masked), and the
normalized action chunk. Pictures are thumbnails: JPEG, every second pixel.</p>
{strips}
<script>{_SCRIPT}</script></body></html>
"""


def write_html(path: Path, plan: StreamPlan, report: dict) -> Path:
    page = render_html(report, shown_samples(plan, report, SAMPLES_PER_DATASET))
    atomic_write(Path(path), page.encode("utf-8"))
    return Path(path)
