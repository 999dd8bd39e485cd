// Messages at the top of a page: errors (the API's own sentence), the connection state, successes.

import { h } from "./dom.js";

export class Notices {
  /** @param {HTMLElement} el an element with class "notices" (made aria-live here). */
  constructor(el) {
    this.el = el;
    this.el.setAttribute("aria-live", "polite");
    this.byKey = new Map();
  }

  /**
   * Show (or replace) the notice called `key`.
   * @param {"error"|"warn"|"ok"|"info"} kind
   * @param {number} [timeoutMs] remove after this long (0 = stay until dismissed/cleared)
   */
  show(key, kind, text, { timeoutMs = 0, dismissible = true } = {}) {
    this.clear(key);
    const note = h(
      "div",
      { class: `notice ${kind}`, role: kind === "error" ? "alert" : "status", dataset: { key } },
      h("div", { class: "notice-text" }, text),
      dismissible ? h("button", { class: "ghost", "aria-label": "Dismiss", onclick: () => this.clear(key) }, "✕") : null,
    );
    this.el.append(note);
    const timer = timeoutMs ? setTimeout(() => this.clear(key), timeoutMs) : null;
    this.byKey.set(key, { note, timer });
    return note;
  }

  error(text, key = "error") { return this.show(key, "error", text); }

  clear(key) {
    const entry = this.byKey.get(key);
    if (!entry) return;
    clearTimeout(entry.timer);
    entry.note.remove();
    this.byKey.delete(key);
  }

  /** Say when the API client is retrying a lost connection and when it is back. */
  watch(api) {
    api.onConnection((state, info) => {
      if (state === "retrying") {
        const secs = Math.round(info.delayMs / 1000) || 1;
        const kept = info.note ? ` ${info.note}` : "";
        this.show("connection", "warn", `Connection lost — retrying in ${secs} s (attempt ${info.attempt}).${kept}`, {
          dismissible: false,
        });
      } else if (state === "restored" && api.retrying === 0) {
        this.show("connection", "ok", info.message || "Connection restored; nothing was lost.", { timeoutMs: 4000 });
      }
    });
  }
}
