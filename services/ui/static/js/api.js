// The JSON API: reads are plain GETs; changes are POSTs with the CSRF token of the session.

export class ApiError extends Error {}

function csrfToken() {
  const match = document.cookie.match(/(?:^|;\s*)pbd_csrf=([^;]+)/);
  return match ? decodeURIComponent(match[1]) : "";
}

async function answer(response) {
  let body = null;
  try { body = await response.json(); } catch { /* not JSON: reported below */ }
  if (!response.ok) throw new ApiError((body && body.error) || `${response.status} ${response.statusText}`);
  return body;
}

export async function get(path, params = {}) {
  const query = new URLSearchParams(Object.entries(params).filter(([, v]) => v !== null && v !== undefined));
  const response = await fetch(query.size ? `${path}?${query}` : path, { credentials: "same-origin" });
  return answer(response);
}

export async function post(path, body = {}) {
  const response = await fetch(path, {
    method: "POST", credentials: "same-origin",
    headers: { "Content-Type": "application/json", "X-CSRF-Token": csrfToken() },
    body: JSON.stringify(body),
  });
  return answer(response);
}

// A command that changes something: POST /api/cmd/<service>/<command>; resolves to its result.
export async function command(service, name, args = {}) {
  return (await post(`/api/cmd/${service}/${name}`, args)).result;
}

// A read-only command: GET /api/<service>/<command>?args.
export async function read(service, name, args = {}) {
  return (await get(`/api/${service}/${name}`, args)).result;
}
