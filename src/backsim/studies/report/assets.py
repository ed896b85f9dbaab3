"""The page's stylesheet and script, inlined into every page (no file or request
outside the page).

The script reads two JSON blocks of the page: ``figures-data`` (the plotly figures,
drawn as they are) and ``series-data`` (:func:`backsim.studies.report.series.series_payload`:
one plot of any variable of the time series, chosen in a selector, with the limits
dashed). It marks the body ``data-ready="yes"`` and ``data-plots="N"`` when done (or
``data-ready="error"``), which the tests read in a headless browser.
"""

from __future__ import annotations

__all__ = ["SCRIPT", "STYLE"]

#: The page's CSS.
STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0;
       color: #222; background: #fafafa; }
header { background: #24364b; color: #fff; padding: 18px 32px; }
header h1 { margin: 0 0 6px 0; font-size: 22px; }
header p { margin: 2px 0; font-size: 13px; color: #d6dde6; }
nav { padding: 8px 32px; background: #e8edf2; font-size: 14px; }
nav a { margin-right: 18px; color: #24364b; text-decoration: none; }
main { padding: 8px 32px 40px 32px; max-width: 1280px; }
section { background: #fff; border: 1px solid #e1e4e8; border-radius: 6px;
          padding: 12px 20px; margin: 18px 0; }
h2 { font-size: 18px; margin: 6px 0 10px 0; }
h3 { font-size: 15px; margin: 14px 0 6px 0; }
table { border-collapse: collapse; font-size: 13px; margin: 6px 0; }
th, td { border-bottom: 1px solid #e6e6e6; padding: 4px 10px; text-align: left; }
thead th { background: #f1f3f5; }
table.numbers td { text-align: right; font-variant-numeric: tabular-nums; }
table.numbers td:first-child { text-align: left; }
table.facts th { width: 170px; vertical-align: top; background: none; }
.good { color: #1a7f37; font-weight: 600; }
.bad { color: #c62828; font-weight: 600; }
.plot { width: 100%; min-height: 420px; }
.note { font-size: 12px; color: #666; }
label { font-size: 14px; margin-right: 8px; }
select { font-size: 14px; padding: 2px 4px; }
#js-errors { color: #c62828; white-space: pre-wrap; }
"""

#: The page's JavaScript: draws the figures and the time series (plotly.js is inlined
#: before it).
SCRIPT = """
(function () {
  var errors = [];
  window.addEventListener("error", function (ev) {
    errors.push(String(ev.message));
    var box = document.getElementById("js-errors");
    if (box) { box.textContent = "JavaScript error: " + errors.join("; "); }
  });
  var figures = JSON.parse(document.getElementById("figures-data").textContent);
  var series = JSON.parse(document.getElementById("series-data").textContent);
  var config = {"responsive": true, "displaylogo": false};
  var drawn = 0;
  figures.forEach(function (f) {
    Plotly.newPlot(f.id, f.figure.data, f.figure.layout, config);
    drawn += 1;
  });
  function unitOf(name) {
    var u = series.units[name] || "";
    return (u && u !== "1") ? " [" + u + "]" : "";
  }
  function drawSeries(name) {
    var traces = series.runs.filter(function (r) { return name in r.columns; })
      .map(function (r, k) {
        return {x: r.time, y: r.columns[name], mode: "lines", name: r.name,
                line: {color: series.colors[k % series.colors.length], width: 1.6}};
      });
    var layout = {title: {text: name + unitOf(name) + " over time", font: {size: 15}},
                  template: undefined, margin: {l: 70, r: 30, t: 50, b: 50}, height: 440,
                  xaxis: {title: {text: "time [s]"}, gridcolor: "#eee"},
                  yaxis: {title: {text: name + unitOf(name)}, gridcolor: "#eee"},
                  plot_bgcolor: "#fff", legend: {orientation: "h", y: -0.18}};
    var shapes = [], notes = [];
    (series.bounds[name] || []).forEach(function (b) {
      var k = series.runs.map(function (r) { return r.name; }).indexOf(b.runs[0]);
      var color = (k >= 0 && b.runs.length < series.runs.length) ?
        series.colors[k % series.colors.length] : "#c62828";
      shapes.push({type: "line", xref: "paper", x0: 0, x1: 1, y0: b.value, y1: b.value,
                   line: {color: color, width: 1, dash: "dash"}});
      notes.push({xref: "paper", x: 1, xanchor: "left", y: b.value, showarrow: false,
                  text: b.label,
                  font: {size: 9, color: color}});
    });
    layout.shapes = shapes;
    layout.annotations = notes;
    layout.margin.r = notes.length ? 110 : 30;
    Plotly.react("series-plot", traces, layout, config);
  }
  var select = document.getElementById("series-select");
  var wanted = decodeURIComponent((location.hash.match(/var=([^&]+)/) || [])[1] || "");
  if (select && series.names.indexOf(wanted) >= 0) { select.value = wanted; }
  if (select && series.names.length) {
    select.addEventListener("change", function () { drawSeries(select.value); });
    drawSeries(select.value);
    drawn += 1;
  }
  document.body.setAttribute("data-plots", String(drawn));
  document.body.setAttribute("data-ready", errors.length ? "error" : "yes");
})();
"""
