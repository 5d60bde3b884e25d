"""The dashboard page's client side: its HTML template and the script that writes the panels
and acknowledges each painted refresh (view/app.py sends them; no Python logic here)."""

from __future__ import annotations

from jinja2 import Template

PANELS = ("header", "readouts", "stick", "answers", "diag")
# Flow control. Once the browser has painted the frame after a refresh it acknowledges the
# refresh's number (``ack``). The numbers and tables (cheap: one innerHTML each) are sent every
# refresh while at most MAX_UNACKED refreshes wait; the charts (each plot repainted) only once the
# page has painted the previous chart update. So a slow or busy browser keeps live numbers and
# gets fewer chart frames, instead of a growing queue of messages.
MAX_UNACKED = 3
# A page silent for this long gets the next refresh anyway. Long: a hidden tab (the browser
# pauses its animation frames) or a starved browser must not be sent a backlog; when it paints
# again it acknowledges and gets the newest state at once.
ACK_TIMEOUT_S = 10.0
# Writes the panels' HTML into the template's elements when the source changes (and once the
# document is ready); an unchanged panel is not touched.
RENDER_PANELS_JS = """
for (const k of Object.keys(src.data)) {
  if (k === 'seq' || k === 'cseq') { continue; }
  const el = document.getElementById('ds-' + k);
  const v = src.data[k][0];
  if (el !== null && el._ds !== v) { el.innerHTML = v; el._ds = v; }
}
const seq = src.data.seq[0];
window.requestAnimationFrame(() => {
  if (ack.value !== String(seq)) { ack.value = String(seq); }
  document.body.dataset.refreshes = String(seq);
  document.body.dataset.chartFrames = String(src.data.cseq[0]);
  document.body.dataset.painted = String(Date.now());
});
"""
TEMPLATE_TEXT = """{% extends base %}
{% block preamble %}
<style>
body {font-family: sans-serif; margin: 6px;}
.ds-main {display: flex; flex-direction: row; gap: 10px; align-items: flex-start;}
.ds-left {width: 440px;}
.ds-left h2 {margin: 2px 0 4px 0; font-size: 20px;}
table.ds {border-collapse: collapse; font-size: 14px; margin: 4px 0;}
table.ds td, table.ds th {padding: 2px 8px; border-bottom: 1px solid #ddd; text-align: left;}
table.ds td.val {font-family: monospace; font-size: 16px; text-align: right; white-space: nowrap;}
.ds-answer-ok {color: #2e7d32;} .ds-answer-no {color: #c62828; font-weight: bold;}
#ds-answers, #ds-diag {font-size: 13px; margin-top: 6px;}
</style>
{% endblock %}
{% block contents %}
<div class="ds-main">
  <div class="ds-left">
    <div id="ds-header"></div>
    {{ embed(roots.toolbar) }}
    <div id="ds-readouts"></div>
    <div id="ds-stick"></div>
    {{ embed(roots.controls) }}
    <div id="ds-answers"></div>
    <div id="ds-diag"></div>
  </div>
  <div>{{ embed(roots.charts) }}</div>
  <div>{{ embed(roots.string) }}</div>
</div>
{# the document's DocumentReady callbacks are roots of their own: give them their tags #}
{% for root in roots %}{% if not root.name %}
<div hidden>{{ embed(root) }}</div>{% endif %}{% endfor %}
{% endblock %}
"""
TEMPLATE = Template(TEMPLATE_TEXT)
