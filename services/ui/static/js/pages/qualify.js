// Qualify: the reports `pbdcell qualify ...` wrote into the UI's qualify_dir, with their plots.

import { get } from "../api.js";
import { esc } from "../dom.js";

export function init() {}

export async function shown(ctx) {
  const box = document.getElementById("qualify");
  const answer = await ctx.act("", () => get("/api/qualify"));
  if (!answer) return;
  const missing = "<p class=\"muted\">The full report (tip, calibration, demonstration, path approximation, form error, "
    + "error budget) comes from <code>pbdcell qualify --simulated --out DIR</code> or "
    + "<code>pbdcell qualify report ... --out DIR</code>.</p>";
  // a report that cannot be read is named with its error; the others show as usual
  const unreadable = (answer.unreadable || []).map((u) => `<section class="report"><h3>${esc(u.subject)} `
    + `<span class="muted">${esc(u.dir || ".")}</span></h3><p class="error">cannot be read: ${esc(u.error)}</p></section>`)
    .join("");
  if (!answer.reports.length) {
    // the UI already watches qualify_dir: a report written into it (or a folder of it) shows here
    const dir = answer.qualify_dir;
    box.innerHTML = (dir
      ? `<p>No qualification results in <code>${esc(dir)}</code> yet. Run <code>pbdcell qualify --simulated --out `
        + `${esc(dir)}/sim</code> (or <code>pbdcell qualify calibration --out ${esc(dir)}/calibration</code>): `
        + "its report shows here.</p>"
      : "<p>No qualification results: the UI has no qualify_dir. Start it with <code>--qualify-dir DIR</code> "
        + "and write reports there with <code>pbdcell qualify ... --out DIR</code>.</p>") + unreadable;
    return;
  }
  box.innerHTML = answer.reports.map((r) => {
    const plots = r.plots.map((name) => `<img alt="${esc(name)}" src="/api/qualify/plot?dir=${encodeURIComponent(r.dir)}`
      + `&name=${encodeURIComponent(name)}">`).join("");
    const link = r.html ? `<p><a href="/api/qualify/html?dir=${encodeURIComponent(r.dir)}" target="_blank">`
      + "open the full report</a></p>" : "";
    const cell = r.cell_profile ? ` <span class="cell-profile">simulated cell: ${esc(r.cell_profile)}</span>` : "";
    return `<section class="report"><h3>${esc(r.subject)} <span class="muted">${esc(r.dir || ".")}</span>${cell}</h3>`
      // tables_html: the report page's own summary tables, rendered (and escaped) by the server
      + link + (r.tables_html ? `<div class="report-tables">${r.tables_html}</div>`
        : r.table ? `<pre>${esc(r.table)}</pre>` : `<pre>${esc(JSON.stringify(r.summary, null, 1))}</pre>`)
      + plots + "</section>";
  }).join("") + unreadable + (answer.reports.some((r) => r.html) ? "" : missing);
}
