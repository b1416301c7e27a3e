// Tiny rendering helpers; every value that came from the bus goes through esc().

export function esc(value) {
  return String(value ?? "").replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}

export function fmt(value, digits = 2) {
  return typeof value === "number" && Number.isFinite(value) ? value.toFixed(digits) : "—";
}

export function kvRows(rows) {
  return rows.map(([k, v]) => `<tr><th>${esc(k)}</th><td>${esc(v)}</td></tr>`).join("");
}

export function when(ns) {
  return typeof ns === "number" ? new Date(ns / 1e6).toISOString().replace("T", " ").slice(0, 19) : "—";
}
