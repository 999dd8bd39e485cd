// The one client of the Stealthnav REST API used by every page.
//
// - Errors the server gives become an ApiError whose message is the server's own sentence
//   (`detail`), so pages can show it as it is.
// - A lost connection (fetch rejects, or a gateway answers 502/503/504) is retried with
//   back-off; requests marked `keep: true` (answers) are retried until they get through, so
//   nothing a person did is lost. Listeners hear "retrying" and "restored" to say so.

export class ApiError extends Error {
  constructor(status, detail, body) {
    super(detail);
    this.name = "ApiError";
    this.status = status;
    this.body = body;
  }
}

/** One sentence out of FastAPI's error shapes: a string, or a list of validation errors. */
export function detailSentence(body, status) {
  const detail = body && body.detail;
  if (typeof detail === "string" && detail) return detail;
  if (Array.isArray(detail) && detail.length) {
    return detail
      .map((d) => {
        const where = (d.loc || []).filter((p) => p !== "body").join(".");
        return where ? `${where}: ${d.msg}` : d.msg;
      })
      .join("; ");
  }
  return `The server answered ${status} without saying why.`;
}

const RETRY_STATUS = new Set([502, 503, 504]);

export class Api {
  /**
   * @param {object} options
   * @param {string} [options.base] prefix of every path ("" = same origin)
   * @param {() => (string|null)} [options.adminToken] the admin token, if any
   * @param {number} [options.attempts] tries for ordinary requests before giving up
   */
  constructor({ base = "", adminToken = () => null, attempts = 4 } = {}) {
    this.base = base;
    this.adminToken = adminToken;
    this.attempts = attempts;
    this.listeners = new Set();
    this.retrying = 0;
  }

  /** `fn(state, info)` with state "retrying" ({attempt, delayMs, error}) or "restored". */
  onConnection(fn) {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  }

  emit(state, info = {}) {
    for (const fn of this.listeners) fn(state, info);
  }

  /**
   * One request. `keep: true` retries a lost connection until it gets through, and `note` is
   * what the "retrying" notice adds about it (say, that an answer is kept).
   */
  async request(method, path, { body, headers = {}, keep = false, note = "", raw = false, admin = false, signal } = {}) {
    const init = { method, headers: { Accept: "application/json", ...headers }, signal };
    if (body instanceof FormData) init.body = body;
    else if (body !== undefined) {
      init.body = JSON.stringify(body);
      init.headers["Content-Type"] = "application/json";
    }
    const token = admin ? this.adminToken() : null;
    if (token) init.headers.Authorization = `Bearer ${token}`;

    let attempt = 0;
    let wasRetrying = false;
    for (;;) {
      attempt += 1;
      let response = null;
      let failure = null;
      try {
        response = await fetch(this.base + path, init);
      } catch (err) {
        if (err.name === "AbortError") throw err;
        failure = err;
      }
      if (response && !RETRY_STATUS.has(response.status)) {
        if (wasRetrying) {
          this.retrying -= 1;
          this.emit("restored", { path });
        }
        return raw ? this.checkRaw(response) : this.decode(response);
      }
      if (!keep && attempt >= this.attempts) {
        if (wasRetrying) this.retrying -= 1;
        const status = response ? response.status : 0;
        throw new ApiError(
          status,
          status
            ? `The server is not answering (${status}); try again in a moment.`
            : "The server cannot be reached; check the connection and try again.",
          null,
        );
      }
      if (!wasRetrying) {
        wasRetrying = true;
        this.retrying += 1;
      }
      const delayMs = Math.min(8000, 500 * 2 ** Math.min(attempt - 1, 4));
      this.emit("retrying", { attempt, delayMs, path, keep, note, error: failure });
      await sleep(delayMs, signal);
    }
  }

  async decode(response) {
    const text = await response.text();
    let body = null;
    if (text) {
      try {
        body = JSON.parse(text);
      } catch {
        body = { detail: text.slice(0, 300) };
      }
    }
    if (!response.ok) throw new ApiError(response.status, detailSentence(body, response.status), body);
    return body;
  }

  async checkRaw(response) {
    if (response.ok) return response;
    await this.decode(response);
    return response;
  }

  get(path, opts) { return this.request("GET", path, opts); }
  post(path, body, opts = {}) { return this.request("POST", path, { ...opts, body }); }
  del(path, opts) { return this.request("DELETE", path, opts); }

  /** A binary download (costmap PNG/NPY/zip, export) as a Blob, with the admin token if needed. */
  async blob(path, opts = {}) {
    const response = await this.request("GET", path, { ...opts, raw: true });
    return response.blob();
  }
}

function sleep(ms, signal) {
  return new Promise((resolve, reject) => {
    const t = setTimeout(resolve, ms);
    if (signal) {
      signal.addEventListener("abort", () => {
        clearTimeout(t);
        reject(new DOMException("aborted", "AbortError"));
      }, { once: true });
    }
  });
}

/** The admin token kept for this browser tab only (asked once per tab). */
export const adminToken = {
  key: "stealthnav.adminToken",
  get() { return sessionStorage.getItem(this.key); },
  set(value) { sessionStorage.setItem(this.key, value); },
  clear() { sessionStorage.removeItem(this.key); },
};

/** The shared client of a page: admin calls carry the token kept in sessionStorage. */
export const api = new Api({ adminToken: () => adminToken.get() });
