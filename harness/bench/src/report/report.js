// report.html's script: builds the page from the JSON in #data (report.json plus the
// scene runs). Plain DOM and SVG, no library, no network. Nothing here computes a
// score: every number shown is in the data.
"use strict";

const page = JSON.parse(document.getElementById("data").textContent);
const R = page.report;
const app = document.getElementById("app");
// The plot crate's palette (plot::PALETTE): twelve colour-blind-safe colours.
const PALETTE = ["#0072b2", "#d55e00", "#009e73", "#e69f00", "#cc79a7", "#56b4e9",
  "#f0e442", "#000000", "#332288", "#882255", "#117733", "#999933"];
const SVGNS = "http://www.w3.org/2000/svg";
// Kept frames are 0.2 s apart (bench::drill::FRAME_EVERY_STEPS); a longer step is a gap.
const FRAME_GAP_S = 0.3;

// ---------- small helpers ----------

function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "class") e.className = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) {
    if (c === null || c === undefined) continue;
    e.append(c instanceof Node ? c : String(c));
  }
  return e;
}

function svg(tag, attrs, ...children) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
}

function num(v, digits = 3) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "n/a";
  const t = v.toFixed(digits);
  return /^-0\.?0*$/.test(t) ? t.slice(1) : t;
}

function signed(v, digits = 3) {
  const t = num(v, digits);
  return t !== "n/a" && v > 0 ? "+" + t : t;
}

// A metric value with its interval, as report.md writes it ("—": too few runs).
function metricText(m, sign = false) {
  if (!m || m.value === null || !Number.isFinite(m.value)) return "n/a";
  const f = sign ? signed : num;
  return m.ci ? `${f(m.value)} [${f(m.ci[0])}, ${f(m.ci[1])}]` : `${f(m.value)} —`;
}

function isMetricValue(v) {
  return v && typeof v === "object" && !Array.isArray(v) && "value" in v && "ci" in v;
}

function unique(xs) { return [...new Set(xs)]; }

function section(id, title, note) {
  const s = el("section", { id }, el("h2", {}, title));
  if (note) s.append(el("p", { class: "note" }, note));
  app.append(s);
  nav.append(el("a", { href: "#" + id }, title));
  return s;
}

// ---------- sortable, filterable tables ----------

// Flattens a row object into [column, value] pairs: nested objects become "a.b",
// metric values stay whole (shown with their interval, sorted by value).
function flatten(obj, prefix = "", out = []) {
  for (const [k, v] of Object.entries(obj)) {
    const key = prefix ? `${prefix}.${k}` : k;
    if (isMetricValue(v) || v === null || typeof v !== "object") out.push([key, v]);
    else if (Array.isArray(v)) out.push([key, v.map((x) => (typeof x === "number" ? num(x) : JSON.stringify(x))).join(", ")]);
    else flatten(v, key, out);
  }
  return out;
}

function sortValue(v) {
  if (isMetricValue(v)) return v.value === null ? -Infinity : v.value;
  return v;
}

function cellText(v, key) {
  if (isMetricValue(v)) return metricText(v, /difference|gap/.test(key));
  if (typeof v === "number") return Number.isInteger(v) ? String(v) : num(v);
  if (v === null || v === undefined) return "—";
  return String(v);
}

// A table of `rows` (objects) with a filter box and click-to-sort headers. `columns`
// picks and orders the flattened keys (all when omitted).
function table(rows, columns, opts = {}) {
  const flat = rows.map((r) => Object.fromEntries(flatten(r)));
  const keys = columns || unique(flat.flatMap((r) => Object.keys(r)));
  const wrap = el("div", {});
  const filter = el("input", { type: "search", placeholder: "filter rows (words, all must match)" });
  const count = el("span", { class: "note" });
  wrap.append(el("div", { class: "controls" }, filter, count));
  const thead = el("thead", {});
  const tbody = el("tbody", {});
  const tableEl = el("table", { class: opts.class || "" }, thead, tbody);
  wrap.append(el("div", { class: "table-wrap" }, tableEl));
  let sortKey = null;
  let sortDir = 1;
  const headRow = el("tr", {});
  for (const k of keys) {
    const th = el("th", { class: "sortable" + (flat.some((r) => typeof r[k] === "string") ? " text" : "") }, k);
    th.addEventListener("click", () => {
      sortDir = sortKey === k ? -sortDir : 1;
      sortKey = k;
      for (const h of headRow.children) h.classList.remove("asc", "desc");
      th.classList.add(sortDir > 0 ? "asc" : "desc");
      render();
    });
    headRow.append(th);
  }
  thead.append(headRow);
  const texts = flat.map((r) => keys.map((k) => cellText(r[k], k)).join(" ").toLowerCase());
  function render() {
    const words = filter.value.toLowerCase().split(/\s+/).filter(Boolean);
    let order = flat.map((_, i) => i).filter((i) => words.every((w) => texts[i].includes(w)));
    if (sortKey !== null) {
      order.sort((a, b) => {
        const x = sortValue(flat[a][sortKey]);
        const y = sortValue(flat[b][sortKey]);
        if (x === y) return a - b;
        if (x === undefined || x === null) return 1;
        if (y === undefined || y === null) return -1;
        return (x < y ? -1 : 1) * sortDir;
      });
    }
    tbody.replaceChildren(...order.map((i) => el("tr", {}, ...keys.map((k) => {
      const v = flat[i][k];
      return el("td", { class: typeof v === "string" ? "text" : "" }, cellText(v, k));
    }))));
    count.textContent = `${order.length} of ${flat.length} rows`;
  }
  filter.addEventListener("input", render);
  if (opts.filter) filter.value = opts.filter;
  render();
  return wrap;
}

// ---------- header and navigation ----------

const nav = el("nav", {});
app.before(nav);
document.getElementById("meta").textContent =
  `seed ${R.seed} · reference ${R.reference ?? "none"} · intervals: 95 % run bootstrap, ` +
  `none below ${R.min_runs} runs · ${page.runs.length} scene runs · ` +
  Object.entries(R.versions).map(([k, v]) => `${k} ${v}`).join(" · ");
if (R.stopped) {
  app.append(el("p", { class: "warning" }, "This run was stopped before every scene ran: a partial report. The runs not run are listed under Failed runs."));
}

const testFamilies = unique(R.results.map((r) => r.family)).filter((f) => f !== "all" && f !== "macro");
const scored = page.predictors;

// ---------- headline: skill over the prior ----------

function headline() {
  const s = section("headline", "Skill over the prior",
    "Each predictor against the position prior on the same frames, per family and regulation " +
    "(all horizons, interactive frames). Positive is better than the prior; a cell outlined " +
    "in black has an interval that excludes zero. Hover a cell for its counts.");
  const skills = ["brier_skill", "skill_accuracy", "skill_nll"].filter((m) => R.results.some((r) => r.metrics[m]));
  if (!skills.length) {
    s.append(el("p", { class: "note" }, "The prior was not scored, so there are no skill scores."));
    return;
  }
  const choice = el("select", { id: "headline-metric" }, ...skills.map((m) => el("option", { value: m }, m)));
  const holder = el("div", {});
  s.append(el("div", { class: "controls" }, el("label", {}, "metric "), choice), holder);
  const draw = () => holder.replaceChildren(heatMap(choice.value));
  choice.addEventListener("change", draw);
  draw();
}

function heatMap(metric) {
  const rows = R.results.filter((r) => r.horizon === "all" && r.metrics[metric]);
  const families = unique(rows.map((r) => r.family));
  const columns = families.flatMap((f) => {
    const regs = unique(rows.filter((r) => r.family === f).map((r) => r.regulation));
    return ["all", ...regs.filter((g) => g !== "all").sort()].filter((g) => regs.includes(g)).map((g) => [f, g]);
  });
  const predictors = scored.filter((p) => p !== "prior" && rows.some((r) => r.predictor === p));
  const find = (p, f, g) => rows.find((r) => r.predictor === p && r.family === f && r.regulation === g);
  // The colour saturates at the 90th percentile of |value|, so one far-off cell (a
  // Brier skill of −3) does not wash out every other; the cell text is exact.
  const magnitudes = rows.filter((r) => r.predictor !== "prior").map((r) => Math.abs(r.metrics[metric].value))
    .filter(Number.isFinite).sort((a, b) => a - b);
  const scale = Math.max(1e-9, magnitudes[Math.floor(0.9 * (magnitudes.length - 1))] ?? 0);
  const head1 = el("tr", {}, el("th", { class: "text" }, "predictor"));
  for (const f of families) {
    const n = columns.filter(([g]) => g === f).length;
    head1.append(el("th", { class: "group", colspan: n }, f));
  }
  const head2 = el("tr", {}, el("th", {}, ""), ...columns.map(([, g]) => el("th", {}, g)));
  const body = predictors.map((p) => el("tr", {}, el("td", { class: "text" }, p), ...columns.map(([f, g]) => {
    const r = find(p, f, g);
    if (!r) return el("td", { class: "cell" }, "—");
    const m = r.metrics[metric];
    const sure = m.ci && (m.ci[0] > 0 || m.ci[1] < 0);
    const td = el("td", {
      class: "cell" + (sure ? " sure" : ""),
      style: `background:${diverging(m.value / scale)}`,
      title: `${p} · ${f} · ${g}: ${metricText(m, true)} · ${r.counts.runs} runs, ${r.counts.events} events, ${r.counts.frames} frames`,
    }, signed(m.value), el("small", {}, m.ci ? `[${signed(m.ci[0])}, ${signed(m.ci[1])}]` : "too few runs"));
    return td;
  })));
  const legend = el("div", { class: "legend-bar" }, "≤ " + signed(-scale),
    el("span", { class: "swatch", style: `background:linear-gradient(90deg, ${diverging(-1)}, ${diverging(0)}, ${diverging(1)})` }),
    "≥ " + signed(scale), " (worse than the prior … better)");
  return el("div", {}, el("div", { class: "table-wrap" }, el("table", { class: "heat" }, el("thead", {}, head1, head2), el("tbody", {}, ...body))), el("p", {}, legend));
}

// Orange (worse) through white to blue (better), for t in [-1, 1].
function diverging(t) {
  if (!Number.isFinite(t)) return "#eee";
  const x = Math.max(-1, Math.min(1, t));
  const [r, g, b] = x < 0 ? [213, 94, 0] : [0, 114, 178];
  const a = Math.abs(x) * 0.75;
  const mix = (c) => Math.round(255 + (c - 255) * a);
  return `rgb(${mix(r)},${mix(g)},${mix(b)})`;
}

// ---------- the tables of report.md ----------

const RESULT_METRICS = ["accuracy", "top2_accuracy", "nll_class", "brier", "ece", "brier_skill",
  "skill_accuracy", "skill_nll", "accuracy_all_frames", "nll_gmm", "coverage_90", "anticipation_s", "flip_rate"];

function resultsSection() {
  const s = section("results", "Results",
    "Every row of report.json: predictor × family × regulation × horizon (\"all\" spans them). " +
    "Click a header to sort; type to filter (e.g. \"all all\" for the family totals).");
  const rows = R.results.map((r) => {
    const o = { predictor: r.predictor, family: r.family, regulation: r.regulation, horizon: r.horizon,
      runs: r.counts.runs, events: r.counts.events, frames: r.counts.frames };
    for (const m of RESULT_METRICS) if (r.metrics[m]) o[m] = r.metrics[m];
    return o;
  });
  s.append(table(rows, null, { filter: "" }));
}

function simpleSection(id, title, note, rows, empty) {
  const s = section(id, title, note);
  if (!rows || !rows.length) s.append(el("p", { class: "note" }, empty));
  else s.append(table(rows));
}

// ---------- inline plots ----------

function plotSection(group) {
  const t = document.querySelector(`template.plots[data-group="${group}"]`);
  if (!t) return;
  const s = section("plots-" + group.replace(/_$/, ""), t.dataset.title);
  const grid = el("div", { class: "plots-grid" });
  grid.append(t.content.cloneNode(true));
  s.append(grid);
}

// ---------- drill-down ----------

function drillSection() {
  const s = section("drill", "Drill-down: a scene, an event, a frame",
    "Pick a family, regulation and scene to see its run's metrics per predictor and its kept " +
    "events (a few per run, chosen as they were labelled: the watched predictor's mistakes first). " +
    "Pick an event to see the scene at a frame before it: lanes in grey, the DIAs' reference paths dashed, each candidate DIA " +
    "shaded by the chosen predictor's probability, the inserted DIA outlined in black, the ego in cyan.");
  const runs = page.runs;
  if (!runs.length) {
    s.append(el("p", { class: "note" }, "No scene runs in this report."));
    return;
  }
  const famSel = el("select", { id: "drill-family" });
  const regSel = el("select", { id: "drill-regulation" });
  const sceneSel = el("select", { id: "drill-scene" });
  s.append(el("div", { class: "controls" },
    el("label", {}, "family "), famSel, el("label", {}, "regulation "), regSel, el("label", {}, "scene "), sceneSel));
  const runInfo = el("div", { id: "drill-run" });
  s.append(runInfo);
  for (const f of unique(runs.map((r) => r.family))) famSel.append(el("option", { value: f }, f));
  const fillRegs = () => {
    regSel.replaceChildren(...unique(runs.filter((r) => r.family === famSel.value).map((r) => r.regulation))
      .map((g) => el("option", { value: g }, g)));
  };
  const fillScenes = () => {
    sceneSel.replaceChildren(...runs.map((r, i) => [r, i])
      .filter(([r]) => r.family === famSel.value && r.regulation === regSel.value)
      .map(([r, i]) => el("option", { value: i }, `${r.scene} (${r.drill ? r.drill.events.length : 0} events kept)`)));
  };
  famSel.addEventListener("change", () => { fillRegs(); fillScenes(); showRun(); });
  regSel.addEventListener("change", () => { fillScenes(); showRun(); });
  sceneSel.addEventListener("change", showRun);
  // Open on the first run with a mispredicted event, so the page starts on a failure.
  const first = runs.findIndex((r) => r.drill && r.drill.events.some((e) => e.mispredicted));
  const start = runs[first >= 0 ? first : 0];
  famSel.value = start.family;
  fillRegs();
  regSel.value = start.regulation;
  fillScenes();
  sceneSel.value = String(runs.indexOf(start));
  showRun();

  function showRun() {
    const run = runs[Number(sceneSel.value)];
    if (!run) { runInfo.replaceChildren(); return; }
    const facts = `${run.events} events, ${run.frames} frames scored, ${run.collisions} collisions, ` +
      `${run.teleports} teleports` + (run.deadlock_at_s !== null ? `, deadlocked at ${num(run.deadlock_at_s, 1)} s` : "");
    const metricRows = Object.entries(run.metrics).map(([p, m]) => ({ predictor: p, ...m }));
    runInfo.replaceChildren(el("h3", {}, run.scene), el("p", { class: "note" }, facts), table(metricRows));
    if (!run.drill) {
      runInfo.append(el("p", { class: "note" }, "No event of this run was kept (none had 2 s of frames with two or more candidates)."));
      return;
    }
    const drill = run.drill;
    const list = el("div", { class: "event-list", id: "drill-events" });
    const view = el("div", { id: "drill-view" });
    runInfo.append(el("h3", {}, "Events"), list, view);
    drill.events.forEach((e, k) => {
      const verdict = drill.predictors.map((p, i) => `${p} ${e.correct[i] ? "✓" : "✗"}`).join(" ");
      const b = el("button", { "data-event": k },
        `${e.vehicle} at ${num(e.event_time, 1)} s into ${e.dias[e.inserted].id} — `,
        el("span", { class: e.mispredicted ? "bad" : "good" }, e.mispredicted ? `${drill.watched} wrong` : `${drill.watched} right`),
        ` · 1 s before: ${verdict}`);
      b.addEventListener("click", () => {
        for (const c of list.children) c.classList.remove("chosen");
        b.classList.add("chosen");
        showEvent(drill, e, view);
      });
      list.append(b);
    });
    // A mispredicted event first: that is what one comes here to see.
    list.children[Math.max(0, drill.events.findIndex((e) => e.mispredicted))].click();
  }
}

function showEvent(drill, event, view) {
  const predSel = el("select", { id: "drill-predictor" }, ...drill.predictors.map((p, i) => el("option", { value: i }, p)));
  predSel.value = String(Math.max(0, drill.predictors.indexOf(drill.watched)));
  const slider = el("input", { type: "range", id: "drill-frame", min: 0, max: event.frames.length - 1, step: 1 });
  // Start at the frame the event was judged at: the latest at least 1 s before it.
  let judged = 0;
  event.frames.forEach((f, k) => { if (event.event_time - f.time >= 1.0 - 1e-9) judged = k; });
  slider.value = String(judged);
  const when = el("span", { id: "drill-time" });
  const sceneSvg = svg("svg", { id: "scene-svg", width: 640, height: 480, viewBox: "0 0 640 480" });
  const probSvg = svg("svg", { id: "prob-svg", width: 640, height: 260, viewBox: "0 0 640 260" });
  const legend = el("div", { id: "drill-legend" });
  view.replaceChildren(
    el("div", {}, el("div", { class: "controls" }, el("label", {}, "shade by "), predSel,
      el("label", {}, "frame "), slider, when), sceneSvg, legend),
    el("div", {}, el("h3", {}, "P(insert) per DIA over time"), probSvg));
  const paths = new Map(drill.paths.map((p) => [p.id, p]));
  const draw = () => {
    const k = Number(slider.value);
    const p = Number(predSel.value);
    const f = event.frames[k];
    when.textContent = `t = ${num(f.time, 1)} s (${num(event.event_time - f.time, 1)} s before the event)`;
    drawScene(sceneSvg, drill, event, f, p, paths);
    drawProbabilities(probSvg, drill, event, k, p);
    legend.replaceChildren(...event.dias.map((d, i) => el("div", {},
      el("span", { style: `color:${PALETTE[i % PALETTE.length]}` }, "■ "),
      `A${i} ${d.id}` + (i === event.inserted ? " (inserted)" : ""))));
  };
  slider.addEventListener("input", draw);
  predSel.addEventListener("change", draw);
  draw();
}

// The point at path coordinate s (linear between vertices, clamped), as the extractor's
// Frenet line places it.
function pointAt(path, s) {
  const n = path.s.length;
  if (n === 1 || s <= path.s[0]) return path.points[0];
  for (let k = 1; k < n; k++) {
    if (s <= path.s[k]) {
      const span = path.s[k] - path.s[k - 1];
      const t = span > 0 ? (s - path.s[k - 1]) / span : 0;
      const [a, b] = [path.points[k - 1], path.points[k]];
      return [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    }
  }
  return path.points[n - 1];
}

// The part of a path between s0 and s1 as points.
function between(path, s0, s1) {
  const pts = [pointAt(path, s0)];
  path.s.forEach((s, k) => { if (s > s0 && s < s1) pts.push(path.points[k]); });
  pts.push(pointAt(path, s1));
  return pts;
}

function drawScene(root, drill, event, frame, p, paths) {
  const W = 640, H = 480, M = 20;
  // Frame the event: where its DIAs and active point were at any kept frame (the view
  // stays put while the slider moves), 12 m around and at least 50 m across.
  const xs = [], ys = [];
  for (const f of event.frames) {
    xs.push(f.active[0]); ys.push(f.active[1]);
    for (const [ix, rear, front] of f.dias) {
      for (const q of between(paths.get(event.dias[ix].path), Math.min(rear, front), Math.max(rear, front))) {
        xs.push(q[0]); ys.push(q[1]);
      }
    }
  }
  const grow = (lo, hi) => { const c = (lo + hi) / 2, h = Math.max(25, (hi - lo) / 2 + 12); return [c - h, c + h]; };
  const [x0, x1] = grow(Math.min(...xs), Math.max(...xs));
  const [y0, y1] = grow(Math.min(...ys), Math.max(...ys));
  const k = Math.min((W - 2 * M) / (x1 - x0), (H - 2 * M) / (y1 - y0));
  const ox = M + ((W - 2 * M) - k * (x1 - x0)) / 2, oy = M + ((H - 2 * M) - k * (y1 - y0)) / 2;
  const at = ([x, y]) => [ox + (x - x0) * k, H - (oy + (y - y0) * k)];
  const line = (pts) => pts.map((q) => at(q).map((v) => v.toFixed(1)).join(",")).join(" ");
  const g = [];
  for (const lane of drill.lanes) {
    g.push(svg("polyline", { points: line(lane), fill: "none", stroke: "#e4e4e4", "stroke-width": (3.2 * k).toFixed(1), "stroke-linecap": "round", "stroke-linejoin": "round" }));
  }
  for (const lane of drill.lanes) {
    g.push(svg("polyline", { points: line(lane), fill: "none", stroke: "#bbb", "stroke-width": 0.6 }));
  }
  // The reference paths the event's DIAs lie on, whole: thin dashes in their DIA's colour.
  const drawnPaths = new Set();
  event.dias.forEach((d, ix) => {
    if (drawnPaths.has(d.path)) return;
    drawnPaths.add(d.path);
    g.push(svg("polyline", { class: "path", points: line(paths.get(d.path).points), fill: "none",
      stroke: PALETTE[ix % PALETTE.length], "stroke-width": 1, "stroke-dasharray": "4 4", "stroke-opacity": 0.7 },
      svg("title", {}, `path p${d.path}`)));
  });
  const probs = frame.probs[p] || [];
  frame.dias.forEach(([ix, rear, front], node) => {
    const path = paths.get(event.dias[ix].path);
    const pts = between(path, Math.min(rear, front), Math.max(rear, front));
    if (ix === event.inserted) {
      g.push(svg("polyline", { class: "inserted", points: line(pts), fill: "none", stroke: "#000", "stroke-width": (2.6 * k + 3).toFixed(1), "stroke-dasharray": "6 3", "stroke-linecap": "butt" }));
    }
    const prob = (probs[node] ?? 0) / 1000;
    g.push(svg("polyline", { class: "dia", "data-dia": ix, points: line(pts), fill: "none", stroke: PALETTE[ix % PALETTE.length],
      "stroke-width": (2.6 * k).toFixed(1), "stroke-opacity": (0.12 + 0.88 * prob).toFixed(3), "stroke-linecap": "butt" },
      svg("title", {}, `A${ix} ${event.dias[ix].id}: P = ${num(prob)}`)));
    // Labels at the DIA's middle, staggered by node so neighbours do not overprint,
    // with a white halo over the lanes.
    const mid = at(pointAt(path, 0.5 * (rear + front)));
    g.push(svg("text", { class: "dia-label", x: (mid[0] + 8).toFixed(1), y: (mid[1] - 8 - 13 * (node % 4)).toFixed(1), "font-size": 11,
      fill: "#222", stroke: "#fff", "stroke-width": 3, "paint-order": "stroke" }, `A${ix} ${num(prob, 2)}`));
  });
  // Boundary vehicles (bit 0: the rear is a vehicle, bit 1: the front is) and the ego,
  // whose front bumper is node 0's rear boundary.
  frame.dias.forEach(([ix, rear, front, bits], node) => {
    const path = paths.get(event.dias[ix].path);
    const mark = (s, ego) => {
      const [x, y] = at(pointAt(path, s));
      g.push(svg("circle", { class: ego ? "ego" : "vehicle", cx: x.toFixed(1), cy: y.toFixed(1), r: ego ? 6 : 4,
        fill: ego ? "#00bcd4" : "#444", stroke: "#000", "stroke-width": ego ? 1.5 : 0.5 }, svg("title", {}, ego ? `ego ${event.vehicle}` : "vehicle")));
    };
    if (bits & 1) mark(rear, node === 0);
    if (bits & 2) mark(front, false);
  });
  const [ax, ay] = at(frame.active);
  g.push(svg("path", { d: `M${ax - 5},${ay - 5}L${ax + 5},${ay + 5}M${ax - 5},${ay + 5}L${ax + 5},${ay - 5}`, stroke: "#000", "stroke-width": 2 }, svg("title", {}, "active point")));
  // A 10 m scale bar.
  g.push(svg("path", { d: `M${W - M - 10 * k},${H - 12}h${10 * k}`, stroke: "#000", "stroke-width": 2 }));
  g.push(svg("text", { x: W - M - 5 * k, y: H - 16, "font-size": 11, "text-anchor": "middle" }, "10 m"));
  root.replaceChildren(...g);
}

function drawProbabilities(root, drill, event, current, p) {
  const W = 640, H = 260, L = 44, Rm = 16, T = 12, B = 36;
  const t0 = event.frames[0].time, t1 = event.event_time;
  const x = (t) => L + (W - L - Rm) * (t - t0) / Math.max(1e-9, t1 - t0);
  const y = (v) => T + (H - T - B) * (1 - v);
  const g = [];
  for (const v of [0, 0.25, 0.5, 0.75, 1]) {
    g.push(svg("line", { x1: L, x2: W - Rm, y1: y(v), y2: y(v), stroke: "#eee" }));
    g.push(svg("text", { x: L - 6, y: y(v) + 4, "font-size": 10, "text-anchor": "end" }, num(v, 2)));
  }
  const span = t1 - t0;
  const step = span > 8 ? 2 : span > 3 ? 1 : 0.5;
  for (let back = 0; back <= span + 1e-9; back += step) {
    const t = t1 - back;
    g.push(svg("line", { x1: x(t), x2: x(t), y1: H - B, y2: H - B + 4, stroke: "#000" }));
    g.push(svg("text", { x: x(t), y: H - B + 16, "font-size": 10, "text-anchor": "middle" }, back === 0 ? "event" : `−${num(back, 1)}`));
  }
  g.push(svg("text", { x: (L + W - Rm) / 2, y: H - 4, "font-size": 11, "text-anchor": "middle" }, `seconds before the event · P(insert) by ${drill.predictors[p]}`));
  g.push(svg("path", { d: `M${L},${T}V${H - B}H${W - Rm}`, fill: "none", stroke: "#000" }));
  event.dias.forEach((d, ix) => {
    let run = [];
    const runs = [];
    let last = -Infinity;
    for (const f of event.frames) {
      const node = f.dias.findIndex((e) => e[0] === ix);
      // A line breaks where the DIA was not a candidate, and where the ego had no frame
      // (kept frames are 0.2 s apart): no value is drawn that was not predicted.
      if (node < 0 || f.time - last > FRAME_GAP_S) { if (run.length) runs.push(run); run = []; }
      last = f.time;
      if (node < 0) continue;
      run.push([x(f.time), y(((f.probs[p] || [])[node] ?? 0) / 1000)]);
    }
    if (run.length) runs.push(run);
    for (const r of runs) {
      g.push(svg("polyline", { points: r.map((q) => q.map((v) => v.toFixed(1)).join(",")).join(" "), fill: "none",
        stroke: PALETTE[ix % PALETTE.length], "stroke-width": ix === event.inserted ? 3 : 1.5 }, svg("title", {}, `A${ix} ${d.id}`)));
    }
  });
  const cx = x(event.frames[current].time);
  g.push(svg("line", { id: "prob-cursor", x1: cx, x2: cx, y1: T, y2: H - B, stroke: "#000", "stroke-dasharray": "3 3" }));
  root.replaceChildren(...g);
}

// ---------- the page, in report.md's order ----------

headline();
simpleSection("transfer", "Transfer: zero-shot against in-domain",
  "The zero-shot model against the conventional model trained on the family itself, on the same runs (gap = zero-shot − in-domain, paired interval).",
  R.transfer, "No transfer table: the suite trains no in-domain models.");
simpleSection("regulation", "The regulation effect",
  "Each regulation against the family's first, on scene pairs that share their layout and demand (paired run bootstrap over the pairs).",
  R.regulation_effects, "No paired regulations in this suite.");
plotSection("accuracy_vs_horizon_");
plotSection("reliability_");
(function domainShift() {
  const d = R.domain_shift;
  simpleSection("domain-shift", "Domain shift",
    d ? `How far each test family's inputs are from the training family's (${d.reference.join(", ")}): MMD² in the generic (Table I) and Cartesian representations, and the transfer gap.` : null,
    d ? d.families : [], "No domain shift: the suite ran no training-family reference scenes.");
})();
plotSection("embedding_");
simpleSection("comparisons", "Paired comparisons",
  `Predictor a − predictor b on the same runs, with paired run-bootstrap intervals (reference: ${R.reference ?? "none"}).`,
  R.comparisons, "No comparisons (one predictor).");
resultsSection();
drillSection();
plotSection("probability_");
plotSection("attention_");
simpleSection("failed", "Failed runs", "Scenes whose run has no result, and why.", R.failed_runs, "None: every scene ran.");
simpleSection("deadlocked", "Deadlocked runs", "Runs that ended early on a deadlock, scored up to then.", R.deadlocked_runs, "None.");
