// Calibrate: guided X-line / Y-line acquisition, the fit with its diagnostics, the history.

import { command, read } from "../api.js";
import { esc, fmt, kvRows, when } from "../dom.js";

let historyLoaded = false;

export function init(ctx) {
  for (const button of document.querySelectorAll("[data-edge-start]")) {
    const edge = button.dataset.edgeStart;
    button.addEventListener("click", () => ctx.act(`start ${edge} line`, () => command("calibrator", "start_edge", { edge })));
  }
  for (const button of document.querySelectorAll("[data-edge-stop]")) {
    button.addEventListener("click", () => ctx.act("stop edge", () => command("calibrator", "stop_edge")));
  }
  for (const button of document.querySelectorAll("[data-verify-start]")) {
    const edge = button.dataset.verifyStart;
    button.addEventListener("click", () => ctx.act(`trace ${edge} for verification`,
      () => command("calibrator", "start_edge", { edge, purpose: "verify" })));
  }
  for (const button of document.querySelectorAll("[data-verify]")) {
    const edge = button.dataset.verify;
    button.addEventListener("click", async () => {
      const v = await ctx.act(`verify ${edge}`, () => command("calibrator", "verify", { edge }));
      if (v) {
        document.getElementById("verify-result").textContent = `${edge}: ${v.points_used} points, deviation RMS `
          + `${fmt(v.deviation_rms_mm, 3)} mm, max ${fmt(v.deviation_max_mm, 3)} mm`;
      }
    });
  }
  document.getElementById("cal-compute").addEventListener("click", async () => {
    const method = document.getElementById("cal-method").value || undefined;
    const result = await ctx.act("compute calibration", () => command("calibrator", "compute", method ? { method } : {}));
    if (!result) return;
    showResult(result.id, result.frame, { operator: ctx.operator });
    loadHistory(ctx);
    const stored = await ctx.act("", () => read("calibrator", "get", { id: result.id }));
    if (stored) { ctx.shown.edgeTraces = [stored.x_line, stored.y_line]; ctx.redraw(); }
  });
  document.getElementById("cal-history").addEventListener("click", async (event) => {
    const button = event.target.closest("button");
    if (!button) return;
    const id = button.dataset.id;
    if (button.dataset.action === "current") {
      await ctx.act(`make ${id} current`, () => command("calibrator", "make_current", { id }));
      loadHistory(ctx);
    } else {
      const stored = await ctx.act("", () => read("calibrator", "get", { id }));
      if (stored) {
        showResult(stored.id, stored.frame, stored);
        ctx.shown.edgeTraces = [stored.x_line, stored.y_line];
        ctx.redraw();
      }
    }
  });
}

export function shown(ctx) { if (!historyLoaded) loadHistory(ctx); }

export function onLive(ctx, what) {
  if (what === "calibration_acquisition") showAcquisition(ctx.store.latest.calibration_acquisition);
  if (what === "user_frame" && ctx.page === "calibrate") loadHistory(ctx);
}

function showAcquisition(a) {
  for (const edge of ["x", "y"]) {
    const active = a.active && a.edge === edge && a.purpose === "calibrate";
    const span = active ? `, span ${fmt(a.span_mm, 1)} mm` : "";
    document.getElementById(`acq-${edge}`).textContent =
      `${a.points[edge] || 0} points${span}${active ? " — collecting" : ""}`;
  }
  document.getElementById("acq-live").textContent = a.active
    ? `Collecting the ${a.edge} ${a.purpose === "verify" ? "verify trace" : "line"}: move the tip ball along the edge.`
    : "Not collecting.";
}

export function showResult(id, frame, stored = {}) {
  const u = frame.uncertainty || {}, d = frame.diagnostics || {};
  const t1m = u.transverse_at_1m_mm || {};
  const rows = [
    ["calibration", id],
    ["operator", stored.operator || "—"],
    ["method", frame.method],
    ["origin (mocap mm)", (frame.origin || []).map((v) => fmt(v, 2)).join(", ")],
    ["edge angle", `${fmt(frame.edge_angle_deg, 3)}° ± ${fmt(u.edge_angle_sigma_deg, 3)}°`],
    ["predicted error 1 m away", `X ${fmt(t1m.x, 2)} mm, Y ${fmt(t1m.y, 2)} mm (RMS, across the axis)`],
    ["origin σ (user mm)", (u.origin_sigma_user_mm || []).map((v) => fmt(v, 3)).join(", ")],
    ["axis angle σ", Object.entries(u.axis_angle_sigma_deg || {}).map(([k, v]) => `${k} ${fmt(v, 4)}°`).join(", ")],
    ["edge model", d.edge_model || "—"],
    ["χ²/dof", fmt(d.chi2_per_dof, 3)],
  ];
  const lines = ["x_line", "y_line"].filter((k) => d[k]).map((k) => {
    const l = d[k];
    return `<tr><td>${k}</td><td>${l.points_kept}/${l.points_in}</td><td>${fmt(l.length_mm, 1)}</td>`
      + `<td>${fmt(l.straightness_rms_mm, 3)}</td><td>${fmt(l.noise_sigma_mm, 3)}</td><td>${fmt(l.corner_gap_mm, 2)}</td></tr>`;
  }).join("");
  const warnings = (d.warnings || []).map((w) => `<li>${esc(typeof w === "string" ? w : JSON.stringify(w))}</li>`).join("");
  document.getElementById("cal-result").innerHTML = `<table class="kv" id="cal-result-table">${kvRows(rows)}</table>`
    + `<table class="grid"><tr><th>edge</th><th>points kept</th><th>length mm</th><th>straightness RMS mm</th>`
    + `<th>noise σ mm</th><th>corner gap mm</th></tr>${lines}</table>`
    + (warnings ? `<p>Warnings:</p><ul>${warnings}</ul>` : `<p class="muted">No warnings.</p>`);
  document.getElementById("cal-result").classList.remove("muted");
}

async function loadHistory(ctx) {
  historyLoaded = true;
  const history = await ctx.act("", () => read("calibrator", "history"));
  if (!history) return;
  const head = "<tr><th>id</th><th>when</th><th>operator</th><th>edge angle</th><th>error 1 m away (X / Y)</th><th></th></tr>";
  document.getElementById("cal-history").innerHTML = head + history.map((c) => {
    const t = c.transverse_at_1m_mm || {};
    const warn = (c.warnings || []).length ? ` ⚠ ${(c.warnings || []).length}` : "";
    return `<tr class="${c.current ? "current" : ""}"><td>${esc(c.id)}${c.current ? " (current)" : ""}</td>`
      + `<td>${when(c.created_ns)}</td><td>${esc(c.operator || "—")}</td><td>${fmt(c.edge_angle_deg, 3)}°</td>`
      + `<td>${fmt(t.x, 2)} / ${fmt(t.y, 2)} mm${warn}</td>`
      + `<td><button data-action="show" data-id="${esc(c.id)}">show</button> `
      + `<button class="needs-login" data-action="current" data-id="${esc(c.id)}" ${ctx.operator && !c.current ? "" : "disabled"}>make current</button></td></tr>`;
  }).join("");
}
