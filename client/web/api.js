// The server's HTTP API as the page uses it: the catalog, renders, movie jobs, and what the
// server's own schemas say it accepts (so the page only sends fields this server knows).

export class Api {
  constructor(token) {
    this.headers = token ? { Authorization: `Bearer ${token}` } : {};
  }

  async json(path, opts = {}) {
    const r = await fetch(path, { ...opts, headers: { ...this.headers, ...(opts.headers || {}) } });
    if (!r.ok) throw new Error(await errorText(r, path));
    return r.json();
  }

  datasets() { return this.json("api/v1/datasets"); }
  histogram(id) { return this.json(`api/v1/datasets/${encodeURIComponent(id)}/histogram`); }

  // POST /api/v1/render -> the image as a Blob.
  async render(body, signal) {
    const r = await fetch("api/v1/render", {
      method: "POST", body: JSON.stringify(body), signal,
      headers: { ...this.headers, "Content-Type": "application/json" },
    });
    if (!r.ok) throw new Error(await errorText(r, "render"));
    return r.blob();
  }

  submitJob(job) {
    return this.json("api/v1/jobs", { method: "POST", body: JSON.stringify(job), headers: { "Content-Type": "application/json" } });
  }
  job(id) { return this.json(`api/v1/jobs/${encodeURIComponent(id)}`); }
  async jobFile(id, file) {
    const r = await fetch(`api/v1/jobs/${encodeURIComponent(id)}/${file}`, { headers: this.headers });
    if (!r.ok) throw new Error(await errorText(r, file));
    return r.blob();
  }

  // The property names of a schema the server serves under /proto/ (open, no token); empty when
  // it has none.
  async schemaProperties(path, sub = (s) => s) {
    try {
      const r = await fetch(`proto/${path}`);
      if (!r.ok) return new Set();
      return new Set(Object.keys(sub(await r.json())?.properties || {}));
    } catch {
      return new Set();
    }
  }
}

async function errorText(r, what) {
  try {
    const e = (await r.json()).error;
    return `${what}: HTTP ${r.status} ${e.code}: ${e.message}`;
  } catch {
    return `${what}: HTTP ${r.status}`;
  }
}

// Hands a Blob to the browser as a download.
export function download(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}
