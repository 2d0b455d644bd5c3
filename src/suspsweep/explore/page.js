// suspsweep explore: the linked views of one study, built from the page's data contract
// (<script id="suspsweep-data">, written by `suspsweep explore`). No network, no Python.
"use strict";
(function () {
  const scriptStart = performance.now();  // ms since navigation: the page and plotly.js parsed
  const D = JSON.parse(document.getElementById("suspsweep-data").textContent);
  const $ = (id) => document.getElementById(id);
  const P = D.points;
  const byId = new Map(P.map((p) => [p.point_id, p]));
  const models = Object.keys(D.models);
  const hasScen = P.some((p) => p.scenario_id !== undefined && p.scenario_id !== null);
  const scenarioIds = hasScen ? [...new Set(P.map((p) => p.scenario_id))].sort((a, b) => a - b) : [];
  const hasLevel = P.some((p) => p.level !== undefined && p.level !== null);
  const levels = hasLevel ? [...new Set(P.map((p) => p.level))].sort((a, b) => a - b) : [];
  // pins in colours no model has (a pin is told from the model it belongs to)
  const PIN_COLORS = ["#000000", "#e377c2", "#8c564b", "#17becf", "#bcbd22", "#ff7f0e", "#7f7f7f", "#9467bd",
                      "#d62728", "#1f77b4", "#2ca02c"].filter((c) => !Object.values(D.models).some((m) => m.color === c));
  const PARCOORDS_LINES = 4000;
  const PLOT_CONFIG = { displaylogo: false, responsive: true };
  const draws = { diagram: 0, freqresp: 0, parcoords: 0 };  // finished redraws of each view
  const plot = (id, traces, layout) => Plotly.react($(id), traces, layout, PLOT_CONFIG).then(() => { draws[id] += 1; });
  const S = {
    model: models.length > 1 ? "all" : models[0], scenario: hasScen ? scenarioIds[0] : null,
    x: D.objectives[0], y: D.objectives[1], safety: false, travel: false,
    levels: new Set(levels), pins: [], brush: {},
  };

  // --- formatting ---------------------------------------------------------------------------
  const unit = (c) => { const u = (D.columns[c] || {}).unit || ""; return u && u !== "-" ? u : ""; };
  const isInf = (v) => v === "inf" || v === "-inf";  // an infinite parameter (F_max: no force limit)
  const num = (v) => (v === null || v === undefined ? "n/a" : isInf(v) ? v : Number(v.toPrecision(4)).toString());
  // a grid value as typed: 12 significant digits (0.34, not 0.33999999999999997 of a linspace)
  const exact = (v) => (isInf(v) ? v : Number(v.toPrecision(12)).toString());
  const yamlValue = (v) => (v === "inf" ? ".inf" : v === "-inf" ? "-.inf" : exact(v));
  const withUnit = (c, v) => `${c} = ${num(v)}${unit(c) ? " " + unit(c) : ""}`;
  const axisTitle = (c) => `${c}${(D.columns[c] || {}).unit ? " [" + D.columns[c].unit + "]" : ""}`;
  const nth = (n) => `${n}${[11, 12, 13].includes(n % 100) ? "th" : ({ 1: "st", 2: "nd", 3: "rd" }[n % 10] || "th")}`;
  const finite = (v) => typeof v === "number" && isFinite(v);
  const label = (m) => (D.models[m] || {}).label || m;
  const scenarioText = (sid) => {
    const e = D.scenarios.find((s) => s.scenario_id === sid);
    return `scenario ${sid}` + (e && e.text ? ` (${e.text})` : "");
  };
  const hoverCache = new Map();
  function hoverText(p) {
    if (hoverCache.has(p.point_id)) return hoverCache.get(p.point_id);
    const head = `<b>${label(p.model)}</b>, point ${p.point_id}` + (p.front ? " (front)" : "")
      + (hasScen ? `<br>${scenarioText(p.scenario_id)}` : "") + (hasLevel ? `<br>refinement level ${p.level}` : "");
    const params = D.models[p.model].params.map((c) => withUnit(c, p[c]));
    const metrics = D.metrics.filter((c) => finite(p[c])).map((c) => withUnit(c, p[c]));
    const flags = ["safety_ok", "travel_ok"].filter((c) => c in p).map((c) => `${c} = ${p[c]}`);
    const text = [head, params.join("<br>"), metrics.join("<br>"), flags.join(", ")].filter((t) => t).join("<br>");
    hoverCache.set(p.point_id, text);
    return text;
  }

  // --- filters --------------------------------------------------------------------------------
  function base(p) {
    return (S.model === "all" || p.model === S.model) && (!hasScen || p.scenario_id === S.scenario)
      && (!hasLevel || S.levels.has(p.level));
  }
  function brushed(p) {
    for (const [col, ranges] of Object.entries(S.brush)) {
      const v = col === "model" ? models.indexOf(p.model) : p[col];
      if (!finite(v)) return false;
      const list = Array.isArray(ranges[0]) ? ranges : [ranges];
      if (!list.some(([lo, hi]) => { const eps = 1e-9 * (Math.abs(hi - lo) + Math.abs(hi));
                                     return v >= lo - eps && v <= hi + eps; })) return false;
    }
    return true;
  }
  const flagged = (p) => base(p) && (!S.safety || p.safety_ok) && (!S.travel || p.travel_ok);
  const passes = (p) => flagged(p) && brushed(p);

  // --- colours --------------------------------------------------------------------------------
  const VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80", "#5ec962", "#addc30", "#fde725"];
  function viridis(t) {
    const x = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1), i = Math.min(VIRIDIS.length - 2, Math.floor(x));
    const a = VIRIDIS[i], b = VIRIDIS[i + 1], f = x - i;
    const ch = (h, k) => parseInt(h.slice(1 + 2 * k, 3 + 2 * k), 16);
    return "rgb(" + [0, 1, 2].map((k) => Math.round(ch(a, k) + f * (ch(b, k) - ch(a, k)))).join(",") + ")";
  }
  const pinColor = (id) => PIN_COLORS[S.pins.indexOf(id) % PIN_COLORS.length];

  // --- the conflict diagram -------------------------------------------------------------------
  const shownModels = () => (S.model === "all" ? models : [S.model]);
  const frontsShown = () => D.fronts.filter((f) => shownModels().includes(f.model)
    && (!hasScen || f.scenario_id === S.scenario));
  const onObjectives = () => D.objectives.length === 2 && S.x === D.objectives[0] && S.y === D.objectives[1];

  function carpetTraces(m) {
    const c = D.models[m].carpet;
    if (!c || S.x === S.y) return [];
    const grid = P.filter((p) => p.model === m && p.carpet_line && flagged(p) && (!hasLevel || p.level === 0)
      && finite(p[S.x]) && finite(p[S.y]));
    const lines = new Map();
    for (const p of grid) {
      const key = `${p[c.freq]}|${c.colour ? p[c.colour] : ""}`;
      if (!lines.has(key)) lines.set(key, []);
      lines.get(key).push(p);
    }
    const groups = new Map(); // colour value -> lines
    for (const pts of lines.values()) {
      pts.sort((a, b) => a[c.along] - b[c.along]);
      const k = c.colour ? pts[0][c.colour] : 0;
      if (!groups.has(k)) groups.set(k, []);
      groups.get(k).push(pts);
    }
    const keys = [...groups.keys()].sort((a, b) => a - b);
    const lo = keys[0], hi = keys[keys.length - 1];
    const traces = keys.map((k, i) => {
      const x = [], y = [];
      for (const pts of groups.get(k)) { for (const p of pts) { x.push(p[S.x]); y.push(p[S.y]); } x.push(null); y.push(null); }
      return { type: "scattergl", mode: "lines", x, y, hoverinfo: "skip", connectgaps: false, legendgroup: "carpet",
               showlegend: i === 0, name: c.colour ? `fixed ${c.freq} and ${c.colour}, ${c.along} varying`
                 : `fixed ${c.freq}, ${c.along} varying`,
               line: { width: 0.8, color: c.colour ? viridis(hi > lo ? (k - lo) / (hi - lo) : 0) : "rgb(150,150,150)" },
               meta: { role: "carpet" } };
    });
    if (c.colour && hi > lo) {  // the colour scale of the lines, drawn by an empty trace
      traces.push({ type: "scatter", mode: "markers", x: [null], y: [null], hoverinfo: "skip", showlegend: false,
                    marker: { color: [lo, hi], cmin: lo, cmax: hi, colorscale: "Viridis", showscale: true, size: 0.1,
                              colorbar: { title: { text: axisTitle(c.colour) }, thickness: 12, len: 0.6 } },
                    meta: { role: "colourbar" } });
    }
    return traces;
  }

  function limitShapes() {
    const lim = D.limits[hasScen ? String(S.scenario) : "all"] || D.limits.all;
    const shapes = [], notes = [];
    if (!lim) return { shapes, notes };
    const lines = { fdyn_rms: [lim.fdyn_limit, "safety limit Fstat/3"], zcw_max: [lim.zcw_max, "travel limit"],
                    zcw_min: [lim.zcw_min, "travel limit"] };
    const shown = P.filter((p) => shownModels().includes(p.model) && passes(p));
    for (const [axis, ref] of [[S.x, "x"], [S.y, "y"]]) {
      if (!(axis in lines) || !finite(lines[axis][0])) continue;
      const [v, what] = lines[axis];
      const vertical = ref === "x";
      const values = shown.map((p) => p[axis]).filter(finite);
      const lo = Math.min(...values), hi = Math.max(...values), room = 0.3 * (hi - lo || Math.abs(hi) || 1);
      if (values.length && (v > hi + room || v < lo - room)) {  // far off the points: said, not drawn (it would squash them)
        const beyond = v > hi ? (vertical ? "right" : "above") : (vertical ? "left" : "below");
        notes.push({ xref: "paper", yref: "paper", x: vertical ? (v > hi ? 1 : 0) : 1, y: vertical ? 1 : (v > hi ? 1 : 0),
                     xanchor: vertical && v < lo ? "left" : "right", yanchor: "bottom", showarrow: false,
                     text: `${what} = ${num(v)} ${unit(axis)}: ${beyond}, off the axis`, font: { color: "firebrick", size: 11 } });
        continue;
      }
      shapes.push({ type: "line", xref: vertical ? "x" : "paper", yref: vertical ? "paper" : "y",
                    x0: vertical ? v : 0, x1: vertical ? v : 1, y0: vertical ? 0 : v, y1: vertical ? 1 : v,
                    line: { color: "firebrick", width: 1.5, dash: "dash" } });
      notes.push({ xref: vertical ? "x" : "paper", yref: vertical ? "paper" : "y", x: vertical ? v : 1, y: vertical ? 1 : v,
                   text: `${what} = ${num(v)} ${unit(axis)}`, showarrow: false, font: { color: "firebrick", size: 11 },
                   xanchor: vertical ? "left" : "right", yanchor: "bottom" });
    }
    return { shapes, notes };
  }

  function drawDiagram() {
    const traces = [];
    if (shownModels().length === 1) traces.push(...carpetTraces(S.model));
    for (const m of shownModels()) {
      const pts = P.filter((p) => p.model === m && !p.front && passes(p) && finite(p[S.x]) && finite(p[S.y]));
      traces.push({ type: "scattergl", mode: "markers", name: `${label(m)}: points (${pts.length})`, legendgroup: m,
                    x: pts.map((p) => p[S.x]), y: pts.map((p) => p[S.y]), customdata: pts.map((p) => p.point_id),
                    hovertext: pts.map(hoverText), hoverinfo: "text",
                    marker: { color: D.models[m].color, size: pts.map((p) => (hasLevel && p.level > 0 ? 7 : 6)),
                              opacity: 0.45,
                              symbol: pts.map((p) => (hasLevel && p.level > 0 ? "diamond" : "circle")) },
                    meta: { role: "cloud", model: m } });
    }
    for (const f of frontsShown()) {
      const pts = f.point_ids.map((i) => byId.get(i)).filter((p) => p && passes(p) && finite(p[S.x]) && finite(p[S.y]));
      if (onObjectives()) pts.sort((a, b) => a[S.x] - b[S.x]);
      traces.push({ type: "scattergl", mode: onObjectives() ? "lines+markers" : "markers",
                    name: `${label(f.model)}: Pareto front (${pts.length} of ${f.point_ids.length})`, legendgroup: f.model,
                    x: pts.map((p) => p[S.x]), y: pts.map((p) => p[S.y]), customdata: pts.map((p) => p.point_id),
                    hovertext: pts.map(hoverText), hoverinfo: "text",
                    marker: { color: D.models[f.model].color, size: 8, line: { color: "black", width: 1 } },
                    line: { color: D.models[f.model].color, width: 2.5 },
                    meta: { role: "front", model: f.model, scenario_id: f.scenario_id } });
    }
    // the pins of the models and scenario shown (the others stay pinned, in the table)
    const pinned = S.pins.map((i) => byId.get(i)).filter((p) => base(p) && finite(p[S.x]) && finite(p[S.y]));
    traces.push({ type: "scattergl", mode: "markers+text", name: "pinned", x: pinned.map((p) => p[S.x]),
                  y: pinned.map((p) => p[S.y]), customdata: pinned.map((p) => p.point_id),
                  text: pinned.map((p) => `#${p.point_id}`), textposition: "top center", hovertext: pinned.map(hoverText),
                  hoverinfo: "text", textfont: { color: pinned.map((p) => pinColor(p.point_id)) },
                  marker: { size: 16, color: "rgba(0,0,0,0)", line: { width: 2.5, color: pinned.map((p) => pinColor(p.point_id)) } },
                  meta: { role: "pins" } });
    const lim = limitShapes();
    const what = S.model === "all" ? "every model" : label(S.model);
    const frontNote = onObjectives() ? "" : ` of ${D.objectives.join(" and ")}, drawn on these axes`;
    plot("diagram", traces, {
      title: { text: `Conflict diagram, ${what}${hasScen ? ", " + scenarioText(S.scenario) : ""}`
               + `<br><span style="font-size:11px">faint: points; bold: Pareto front${frontNote}; click a point to pin it</span>`,
               font: { size: 14 } },
      xaxis: { title: { text: axisTitle(S.x) }, zeroline: false }, yaxis: { title: { text: axisTitle(S.y) }, zeroline: false },
      legend: { orientation: "h", y: -0.18, font: { size: 10 } }, hovermode: "closest", margin: { t: 70, r: 20, b: 40, l: 70 },
      shapes: lim.shapes, annotations: lim.notes, uirevision: `${S.model}|${S.scenario}|${S.x}|${S.y}`,
    });
    const shown = traces.filter((t) => t.meta && (t.meta.role === "cloud" || t.meta.role === "front"))
      .reduce((n, t) => n + t.x.length, 0);
    const all = P.filter(base).length;
    $("status").textContent = `${shown} of ${all} points on this page pass the filters`;
  }

  // --- frequency responses of the pinned points -----------------------------------------------
  const TICKS = [0.1, 0.2, 0.5, 1, 2, 5, 10, 20];
  function drawFreqresp() {
    const f = D.freqresp.freq_hz, traces = [];
    for (const id of S.pins) {
      const r = D.freqresp.points[String(id)];
      if (!r) continue;
      const p = byId.get(id), color = pinColor(id);
      const name = `#${id} ${label(p.model)}` + (hasScen ? `, scenario ${p.scenario_id}` : "");
      traces.push({ type: "scatter", mode: "lines", x: f, y: r.acc, name, legendgroup: String(id), line: { color },
                    hovertemplate: "%{x:.3g} Hz: %{y:.4g} (m/s²)/m<extra>" + name + "</extra>", meta: { role: "acc", id } });
      traces.push({ type: "scatter", mode: "lines", x: f, y: r.fdyn.map((v) => v / 1000), name, legendgroup: String(id),
                    showlegend: false, line: { color }, xaxis: "x2", yaxis: "y2",
                    hovertemplate: "%{x:.3g} Hz: %{y:.4g} kN/m<extra>" + name + "</extra>", meta: { role: "fdyn", id } });
    }
    const empty = traces.length === 0;
    const hint = S.pins.length === 0 ? "click a point of the conflict diagram:<br>its responses appear here"
      : "no response stored for the pinned points:<br>front points have theirs; write the page with --pin ID<br>"
        + "for others (models with a linear form only)";
    plot("freqresp", traces, {
      title: { text: "Frequency responses of the pinned settings (linear model)", font: { size: 14 } },
      grid: { rows: 2, columns: 1, pattern: "independent" },
      xaxis: { type: "log", range: [Math.log10(f[0]), Math.log10(f[f.length - 1])], matches: "x2", tickvals: TICKS },
      xaxis2: { type: "log", title: { text: "frequency [Hz, log scale]" }, tickvals: TICKS },
      yaxis: { title: { text: "|H zg→zc''| [(m/s²)/m]" }, rangemode: "tozero" },
      yaxis2: { title: { text: "|H zg→Fdyn| [kN/m]" }, rangemode: "tozero" },
      legend: { orientation: "h", y: -0.2, font: { size: 10 } }, margin: { t: 50, r: 20, b: 40, l: 70 },
      annotations: empty ? [{ xref: "paper", yref: "paper", x: 0.5, y: 0.5, showarrow: false,
                              text: hint }] : [],
    });
  }

  // --- parallel coordinates with brushing -----------------------------------------------------
  let dimCols = [];
  function drawParcoords() {
    const pts = P.filter(flagged);
    const objectives = [...new Set([S.x, S.y, ...D.objectives, ...["zcw_rms"].filter((c) => D.metrics.includes(c))])];
    // a parameter without a finite value on the page (F_max = inf: no force limit) has no axis
    const params = S.model === "all" ? [] : D.models[S.model].params.filter((c) => pts.some((p) => finite(p[c])));
    dimCols = S.model === "all" ? ["model", ...objectives] : [...params, ...objectives];
    for (const c of Object.keys(S.brush)) if (!dimCols.includes(c)) delete S.brush[c];  // its axis is gone
    const all = pts.filter((p) => dimCols.every((c) => c === "model" || finite(p[c])));
    // at most PARCOORDS_LINES lines: every front point and an even share of the rest (software
    // WebGL draws a few thousand lines a second); the brushing still filters every point
    const others = all.filter((p) => !p.front), fronts = all.filter((p) => p.front);
    const step = Math.max(1, Math.ceil(others.length / Math.max(1, PARCOORDS_LINES - fronts.length)));
    const rows = step === 1 ? all : [...others.filter((_, i) => i % step === 0), ...fronts];
    const dims = dimCols.map((c) => {
      const d = c === "model"
        ? { label: "model", values: rows.map((p) => models.indexOf(p.model)), tickvals: models.map((_, i) => i),
            ticktext: models, range: [-0.5, models.length - 0.5] }
        : { label: axisTitle(c), values: rows.map((p) => p[c]) };
      if (S.brush[c]) d.constraintrange = S.brush[c];
      return d;
    });
    $("parcoords-note").textContent = `Parameters and objectives: ${rows.length === all.length ? rows.length + " points"
      : rows.length + " of " + all.length + " points drawn (every front point, every " + nth(step) + " other)"}`
      + "; dark lines: front points. Drag along an axis to brush a range: the other views keep only the points inside it.";
    plot("parcoords", [{
      type: "parcoords", dimensions: dims, labelfont: { size: 11 }, tickfont: { size: 10 },
      line: { color: rows.map((p) => (p.front ? 1 : 0)), colorscale: [[0, "rgb(190,190,190)"], [1, "rgb(20,20,20)"]],
              cmin: 0, cmax: 1 },
    }], { margin: { t: 50, r: 60, b: 30, l: S.model === "all" ? 120 : 70 } });
  }
  function readBrush() {
    const dims = ($("parcoords").data || [{}])[0].dimensions || [];
    const brush = {};
    // by label, not position: dragging an axis sideways reorders the dimensions in place
    const column = new Map(dimCols.map((c) => [c === "model" ? "model" : axisTitle(c), c]));
    dims.forEach((d) => {
      const r = d.constraintrange;
      if (r && r.length && column.has(d.label)) brush[column.get(d.label)] = r;
    });
    S.brush = brush;
    timed("brush", drawDiagram);
    $("clear-brush").disabled = Object.keys(brush).length === 0;
  }

  // --- pinned settings ------------------------------------------------------------------------
  const setLine = (p) => {
    const sets = D.models[p.model].set_params.map((c) => `--set ${c}=${exact(p[c])}`);
    const scen = hasScen ? (D.scenarios.find((s) => s.scenario_id === p.scenario_id) || { assignments: {} }).assignments : {};
    sets.push(...Object.entries(scen).map(([k, v]) => `--set ${k}=${v}`));
    return `suspsweep simulate ${D.config_source || "CONFIG.yaml"} --model ${p.model} ${sets.join(" ")}`;
  };
  const yamlOf = (p) => {
    const grid = D.models[p.model].set_params.map((c) => `${c}: [${yamlValue(p[c])}]`).join(", ");
    const scen = hasScen ? `    # ${scenarioText(p.scenario_id)}\n` : "";
    return `  - kind: ${p.model}  # point ${p.point_id}\n${scen}    grid: {${grid}}`;
  };
  function copy(text) {
    const area = $("copy-area");
    area.value = text;
    area.select();
    let done = false;
    try { done = document.execCommand("copy"); } catch (e) { done = false; }
    if (navigator.clipboard && window.isSecureContext) navigator.clipboard.writeText(text).catch(() => {});
    $("copied").textContent = done ? "copied to the clipboard (also shown below)" : "shown below: select and copy";
  }
  function drawPins() {
    const head = ["", "point", "model", ...(hasScen ? ["scenario"] : []), ...(hasLevel ? ["level"] : []), "parameters",
                  ...D.objectives.map(axisTitle), "safety_ok", "travel_ok", "response", "copy", ""];
    $("pin-table").tHead.innerHTML = "<tr>" + head.map((h) => `<th>${h}</th>`).join("") + "</tr>";
    const body = $("pin-table").tBodies[0];
    body.innerHTML = "";
    for (const id of S.pins) {
      const p = byId.get(id), tr = document.createElement("tr");
      tr.dataset.pointId = String(id);
      const cells = [`<span class="swatch" style="background:${pinColor(id)}"></span>`, String(id), label(p.model),
                     ...(hasScen ? [String(p.scenario_id)] : []), ...(hasLevel ? [String(p.level)] : []),
                     D.models[p.model].params.map((c) => withUnit(c, p[c])).join(", "),
                     ...D.objectives.map((c) => num(p[c])), String(p.safety_ok), String(p.travel_ok),
                     D.freqresp.points[String(id)] ? "drawn" : (D.models[p.model].linear
                       ? `not stored: write the page with <code>--pin ${id}</code>` : "no linear model")];
      tr.innerHTML = cells.map((c) => `<td>${c}</td>`).join("")
        + "<td><button type=\"button\" data-copy=\"set\">--set</button> <button type=\"button\" data-copy=\"yaml\">YAML</button></td>"
        + "<td><button type=\"button\" data-unpin>unpin</button></td>";
      tr.querySelector("[data-copy=set]").onclick = () => copy(setLine(p));
      tr.querySelector("[data-copy=yaml]").onclick = () => copy("models:\n" + yamlOf(p));
      tr.querySelector("[data-unpin]").onclick = () => togglePin(id);
      body.appendChild(tr);
    }
    $("copy-all").disabled = S.pins.length === 0;
  }
  function togglePin(id) {
    const i = S.pins.indexOf(id);
    if (i >= 0) S.pins.splice(i, 1); else S.pins.push(id);
    timed("pin", () => { drawDiagram(); drawFreqresp(); drawPins(); });
  }

  // --- controls -------------------------------------------------------------------------------
  function options(select, values, text, selected) {
    select.innerHTML = values.map((v) => `<option value="${v}"${v === selected ? " selected" : ""}>${text(v)}</option>`).join("");
  }
  function pinsNote() {
    const how = D.method === "exact"
      ? " These results are the exact stationary rms (Lyapunov): simulate runs the RK4 kernel on the config's finite road, "
        + "whose rms differs by a few per cent."
      : "";
    $("pins-note").textContent = `The command line names the config as the sweep recorded it (${D.config_source || "unknown"}): `
      + "relative to the folder the sweep was run from, so run it from there." + how;
  }
  function header() {
    const prov = D.provenance, r = prov.results || {};
    $("title").textContent = `suspsweep explore: ${prov.page.results}`;
    $("provenance").textContent = [`results ${prov.page.results}`, r.source ? `from config ${r.source}` : null,
      r.fingerprint ? `fingerprint ${r.fingerprint}` : null, r.version ? `suspsweep ${r.version}` : null,
      `fronts: ${prov.page.fronts || "computed from the results"} (objectives ${D.objectives.join(", ")})`]
      .filter((t) => t).join("; ");
    const d = D.decimation;
    const thinned = Object.entries(d.per_model).filter(([, v]) => v.stride > 1);
    const whole = Object.entries(d.per_model).filter(([, v]) => v.stride === 1).map(([m]) => label(m));
    $("decimation").textContent = d.decimated
      ? `This page holds ${P.length} of the study's ${d.rows} ok points: every front point (${d.front_points}), `
        + (hasLevel ? "every refined point, " : "") + "and, as the faint cloud, "
        + thinned.map(([m, v]) => `every ${nth(v.stride)} ${v.by === "carpet lines" ? "carpet line" : "point"} of `
          + `${label(m)} (of its ${v.candidates} grid points off the fronts)`).join(", ")
        + (whole.length ? `; every point of ${whole.join(", ")}` : "") + "."
      : `This page holds every ok point of the study (${d.rows}).`;
  }
  function controls() {
    options($("model"), models.length > 1 ? ["all", ...models] : models, (m) => (m === "all" ? "all models" : label(m)), S.model);
    if (hasScen) options($("scenario"), scenarioIds, scenarioText, S.scenario); else $("scenario-box").style.display = "none";
    options($("x"), D.metrics, axisTitle, S.x);
    options($("y"), D.metrics, axisTitle, S.y);
    if (hasLevel) {
      $("levels-box").innerHTML = "levels " + levels.map((l) =>
        `<label><input type="checkbox" data-level="${l}" checked> ${l}</label>`).join(" ");
      $("levels-box").querySelectorAll("input").forEach((box) => box.addEventListener("change", () => {
        const l = Number(box.dataset.level);
        if (box.checked) S.levels.add(l); else S.levels.delete(l);
        drawAll();
      }));
    }
    $("model").addEventListener("change", (e) => { S.model = e.target.value; S.brush = {}; drawAll(); });
    $("scenario").addEventListener("change", (e) => { S.scenario = Number(e.target.value); drawAll(); });
    $("x").addEventListener("change", (e) => { S.x = e.target.value; drawAll(); });
    $("y").addEventListener("change", (e) => { S.y = e.target.value; drawAll(); });
    $("only-safety").addEventListener("change", (e) => { S.safety = e.target.checked; drawAll(); });
    $("only-travel").addEventListener("change", (e) => { S.travel = e.target.checked; drawAll(); });
    $("clear-brush").addEventListener("click", () => { S.brush = {}; drawAll(); });
    $("copy-all").addEventListener("click", () => copy("models:\n" + S.pins.map((i) => yamlOf(byId.get(i))).join("\n")));
  }
  const timings = {};  // ms of the last draw of each view (what "responsive" is measured by)
  const timed = (name, draw) => { const t = performance.now(); draw(); timings[name] = performance.now() - t; };
  function drawAll() {
    timed("diagram", drawDiagram); timed("parcoords", drawParcoords); timed("freqresp", drawFreqresp);
    timed("pins", drawPins);
    $("clear-brush").disabled = Object.keys(S.brush).length === 0;
  }

  const start = performance.now();
  header();
  pinsNote();
  controls();
  drawAll();
  timings.first_draw = performance.now() - start;
  timings.script_start = scriptStart;
  $("diagram").on("plotly_click", (ev) => {
    const pt = ev.points && ev.points[0];
    if (pt && pt.customdata !== undefined && byId.has(pt.customdata)) togglePin(pt.customdata);
  });
  $("parcoords").on("plotly_restyle", readBrush);

  // what a test (or a curious user at the console) reads of the page's state
  window.suspsweepExplore = {
    state: S, data: D, timings,
    draws,
    reset: () => {  // the page as it opened: all models, no filter, no brush, no pin
      Object.assign(S, { model: models.length > 1 ? "all" : models[0], scenario: hasScen ? scenarioIds[0] : null,
                         x: D.objectives[0], y: D.objectives[1], safety: false, travel: false, brush: {}, pins: [] });
      S.levels = new Set(levels);
      $("model").value = S.model; $("x").value = S.x; $("y").value = S.y;
      if (hasScen) $("scenario").value = String(S.scenario);
      $("only-safety").checked = false; $("only-travel").checked = false;
      $("levels-box").querySelectorAll("input").forEach((box) => { box.checked = true; });
      drawAll();
    },
    drawnFrontIds: () => $("diagram").data.filter((t) => t.meta && t.meta.role === "front").flatMap((t) => t.customdata),
    drawnIds: () => $("diagram").data.filter((t) => t.meta && (t.meta.role === "front" || t.meta.role === "cloud"))
      .flatMap((t) => t.customdata),
    pixelOf: (id) => {  // the page position of a point of the diagram [CSS px]
      const gd = $("diagram"), p = byId.get(id), xa = gd._fullLayout.xaxis, ya = gd._fullLayout.yaxis;
      const box = gd.getBoundingClientRect();
      return { x: box.left + xa._offset + xa.l2p(p[S.x]), y: box.top + ya._offset + ya.l2p(p[S.y]) };
    },
    ready: true,
  };
})();
