// The gyrocompass live view: one EventSource, one snapshot an event, charts drawn with uPlot.
"use strict";

const charts = {};          // id -> {plot, signature}
const H = 3600;

function $(id) { return document.getElementById(id); }

function hms(s) {
  if (s === null || s === undefined || !isFinite(s)) return "-";
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return `${h}:${String(m).padStart(2, "0")}:${String(r).padStart(2, "0")}`;
}

function fmt(v, digits) {
  if (v === null || v === undefined || !isFinite(v)) return "-";
  return Math.abs(v) < 1e-2 && v !== 0 ? v.toPrecision(4) : v.toFixed(digits);
}

function wrap180(a) { return ((a + 180) % 360 + 360) % 360 - 180; }

function width() { return Math.min(1060, document.body.clientWidth - 20); }

// draw or update a chart; a new set of series (signature) builds it anew
function chart(id, parent, title, signature, series, data, opts = {}) {
  let c = charts[id];
  if (!c || c.signature !== signature) {
    if (c) { c.plot.destroy(); c.box.remove(); }
    const box = document.createElement("div");
    box.id = id;
    parent.appendChild(box);
    const o = Object.assign({title: title, width: width(), height: 260, series: [{label: "time (h)"}, ...series],
                             scales: {x: {time: false}}, axes: [{label: opts.xlabel || "time (h)"}, {label: opts.ylabel || ""}]},
                            opts.uplot || {});
    c = charts[id] = {plot: new uPlot(o, data, box), signature: signature, box: box};
  } else {
    c.plot.setData(data);
  }
  c.box.dataset.drawn = String(data[0].length);
  return c;
}

const line = (label, stroke, extra = {}) => Object.assign({label: label, stroke: stroke, width: 1.5, spanGaps: true}, extra);
const dots = (label, stroke) => ({label: label, stroke: stroke, fill: stroke, paths: () => null, points: {show: true, size: 5}});

function figureEstimate(i, f, parent) {
  const d = f.data, q = d.quantity || {};
  const t = d.t_s.map(x => x / H);
  const angle = q.is_angle, ref = d.reference;
  let y, lo, hi, series, label;
  if (angle && ref !== null && ref !== undefined) {
    y = d.value.map(v => wrap180(v - ref));
    hi = d.sd.map(s => 2 * s); lo = d.sd.map(s => -2 * s);
    label = `error of the ${q.label} (${q.unit})`;
    series = [line("error", "#1f77b4"), line("+2-sigma", "#999", {dash: [4, 3]}), line("-2-sigma", "#999", {dash: [4, 3]})];
  } else {
    y = d.value; hi = d.value.map((v, k) => v + 2 * d.sd[k]); lo = d.value.map((v, k) => v - 2 * d.sd[k]);
    label = `${q.label} (${q.unit})`;
    series = [line("estimate", "#1f77b4"), line("+2-sigma", "#999", {dash: [4, 3]}), line("-2-sigma", "#999", {dash: [4, 3]})];
  }
  const data = [t, y, hi, lo];
  if (!angle && ref !== null && ref !== undefined) { series.push(line(`reference ${fmt(ref, 6)}`, "#000")); data.push(t.map(() => ref)); }
  const clip = v => (v === null || !isFinite(v)) ? null : Math.max(-1e6, Math.min(1e6, v));
  return chart(`figure-${i}`, parent, f.caption, `estimate-${series.length}`, series, data.map((col, k) => k ? col.map(clip) : col),
               {ylabel: label});
}

function figureEstimators(i, f, parent) {
  const names = Object.keys(f.data.by_estimator), ref = f.data.reference;
  const palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
  const tables = names.map(n => {
    const [t, h] = f.data.by_estimator[n];
    return [t.map(x => x / H), h.map(v => ref === null || ref === undefined ? v : wrap180(v - ref))];
  });
  const data = uPlot.join(tables);
  const series = names.map((n, k) => line(n, palette[k % palette.length]));
  return chart(`figure-${i}`, parent, f.caption, `estimators-${names.join(",")}`, series, data,
               {ylabel: ref === null || ref === undefined ? "heading (deg)" : "error (deg)"});
}

function figureInnovations(i, f, parent) {
  const t = f.data.t_s.map(x => x / H);
  return chart(`figure-${i}`, parent, f.caption, "innovations", [line("NIS", "#1f77b4"), line("its mean if consistent", "#000", {dash: [4, 3]})],
               [t, f.data.nis, t.map(() => f.data.dof)], {ylabel: "normalised innovation squared"});
}

function figureSine(i, f, parent) {
  const d = f.data;
  const fine = [];
  const p0 = Math.min(...d.positions_deg), p1 = Math.max(...d.positions_deg);
  for (let k = 0; k <= 200; k++) fine.push(p0 + (p1 - p0) * k / 200);
  const data = uPlot.join([[d.positions_deg, d.delta_deg_s.map(v => v * 1e3)],
                           [fine, fine.map(p => d.amplitude_deg_s * 1e3 * Math.cos((d.heading_deg + p) * Math.PI / 180))]]);
  return chart(`figure-${i}`, parent, f.caption, "sine", [dots("differenced rate (eq. 3)", "#1f77b4"), line("fitted sine", "#d62728")],
               data, {xlabel: "stage angle (deg)", ylabel: "1e-3 deg/s"});
}

function figureCampaign(i, f, parent) {
  const names = Object.keys(f.data.estimators);
  const palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
  const tables = [], series = [];
  names.forEach((n, k) => {
    const e = f.data.estimators[n], c = palette[k % palette.length], t = e.t_s.map(x => x / H);
    tables.push([t, e.abs_error_p95], [t, e.abs_error_p50], [t, e.two_sigma_median]);
    series.push(line(`${n}: p95 |error|`, c, {width: 2}), line(`${n}: median |error|`, c, {width: 1}),
                line(`${n}: median 2-sigma`, c, {dash: [4, 3]}));
  });
  if (!tables.length) return null;
  return chart(`figure-${i}`, parent, f.caption, `campaign-${names.join(",")}`, series, uPlot.join(tables),
               {ylabel: f.data.unit, uplot: {scales: {x: {time: false}, y: {distr: 3}}}});
}

const FIGURES = {estimate: figureEstimate, estimators: figureEstimators, innovations: figureInnovations, sine: figureSine,
                 campaign: figureCampaign};

function show(snap) {
  $("event-id").dataset.id = String(snap.version);
  $("event-id").textContent = `event ${snap.version}`;
  const st = $("state");
  st.dataset.state = snap.state || "waiting";
  st.textContent = snap.message || snap.state || "";
  $("session").textContent = snap.session || "";
  const dmg = $("damage");
  dmg.hidden = !snap.damage;
  dmg.textContent = snap.damage || "";
  if (!snap.protocol) return;
  $("protocol").textContent = snap.protocol;
  $("sensor").textContent = snap.sensor;
  $("latitude").textContent = fmt(snap.latitude_deg, 3);
  $("elapsed").textContent = hms(snap.elapsed_s);
  $("remaining").textContent = snap.state === "running" ? hms(snap.remaining_s) : "-";
  $("n-estimates").textContent = String(snap.n_estimates);
  $("n-estimates-label").textContent = snap.counter_label || "estimates";
  const r = snap.readout || {};
  $("readout-label").textContent = r.label || "";
  const digits = r.unit === "deg" ? 2 : (r.unit ? 6 : 0);  // a count (a static recording's samples) has none
  $("readout-value").textContent = fmt(r.value, digits);
  $("readout-two-sigma").textContent = fmt(r.two_sigma, digits);
  $("readout-unit").textContent = r.unit || "";
  const noSigma = r.two_sigma === null || r.two_sigma === undefined;
  $("readout-pm").hidden = $("readout-two-sigma").hidden = noSigma;
  $("readout-note").textContent = r.note !== undefined ? (r.note ? `(${r.note})` : "") : "(2-sigma)";
  $("readout-value").dataset.final = r.final ? "1" : "0";
  const a = snap.acquisition;
  if (!a) { $("acquisition").textContent = "-"; } else {
  const lost = ["dropped_frames", "crc_errors", "duplicates", "gaps"].filter(k => a[k]).map(k => `${k.replace("_", " ")} ${a[k]}`);
  $("acquisition").textContent = `${a.rate_hz} Hz, ${a.samples} samples, ${a.flagged} flagged` + (lost.length ? `, ${lost.join(", ")}` : "");
  }
  const w = $("warning");
  w.hidden = !snap.warning;
  w.textContent = snap.warning ? `Warning: ${snap.warning}` : "";
  const res = $("result");
  res.hidden = !snap.result;
  if (snap.result) {
    res.innerHTML = "";
    const q = r.unit ? `${r.label} ${fmt(r.value, r.unit === "deg" ? 2 : 6)} +- ${fmt(r.two_sigma, r.unit === "deg" ? 2 : 6)} ${r.unit} (2-sigma). ` : "";
    res.append(`Result: ${q}`);
    const link = document.createElement("a");
    link.href = "report"; link.textContent = "the report"; link.target = "_blank";
    res.append(link);
  }
  const parent = $("figures");
  (snap.figures || []).forEach((f, i) => { const draw = FIGURES[f.kind]; if (draw) draw(i, f, parent); });
  // how many points the protocol's first figure draws (the pairs of a seek)
  parent.dataset.drawn = charts["figure-0"] ? charts["figure-0"].box.dataset.drawn : "0";
  const rate = snap.rate, dw = snap.dwells;
  $("rate-panel").hidden = !(rate && rate.t_s.length);
  $("temperature-panel").hidden = !(snap.temperature && snap.temperature.t_s.length);
  $("stage-panel").hidden = !(snap.moves && snap.moves.t_s.length);
  if (rate && rate.t_s.length) {
    const data = uPlot.join([[rate.t_s.map(x => x / H), rate.min, rate.max], [dw.t_s.map(x => x / H), dw.rate_deg_s]]);
    chart("rate", $("rate-plot"), "", "rate", [line("min", "#9ecae1", {width: 1}), line("max", "#9ecae1", {width: 1}), dots("dwell mean", "#d62728")],
          data, {ylabel: "rate (deg/s)", uplot: {bands: [{series: [2, 1], fill: "rgba(31,119,180,0.25)"}]}});
  }
  const T = snap.temperature;
  if (T && T.t_s.length) {
    chart("temperature", $("temperature-plot"), "", "temperature", [line("temperature", "#ff7f0e")],
          [T.t_s.map(x => x / H), T.mean], {ylabel: "degC"});
  }
  const m = snap.moves;
  if (m && m.t_s.length) {
    chart("stage", $("stage-plot"), "", "stage", [dots("commanded", "#2ca02c"), line("read back", "#555", {paths: uPlot.paths.stepped({align: 1})})],
          [m.t_s.map(x => x / H), m.commanded_deg, m.read_back_deg], {ylabel: "stage angle (deg)"});
  }
}

const source = new EventSource("events");
let received = 0;  // snapshots this page has drawn (a benchmark reads it)
source.addEventListener("snapshot", ev => {
  try { show(JSON.parse(ev.data)); received += 1; document.body.dataset.received = String(received); }
  catch (e) { console.error(e); }
});
source.onerror = () => {
  const st = $("state");
  if (["completed", "failed", "interrupted", "damaged"].includes(st.dataset.state)) {
    source.close();  // a run --view's server ends with the run: what is shown is final
    st.textContent += " (the view has stopped; 'gyrocompass view SESSION' serves it again)";
  } else {
    st.textContent = "connection lost: retrying";
  }
};
