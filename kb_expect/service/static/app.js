/* The kb-expect dashboard (SPEC §6): the scenes, one scene's normality tree, its
 * violations and a live plot of its normality, read from the service's API.
 *
 * How it talks to the service:
 * - Every API call carries `Authorization: Bearer <token>`. The token is asked once and
 *   kept in sessionStorage (this tab only); a 401 asks for it again.
 * - The stream (`GET /scenes/{id}/stream`, Server-Sent Events) is read with fetch() and a
 *   stream reader, not EventSource: EventSource cannot send the Authorization header, and
 *   the service refuses tokens in query strings. The `id:`/`event:`/`data:` lines are parsed
 *   here, and a dropped stream is reopened with `Last-Event-ID`, so nothing is missed.
 * - Everything that comes from a request (entity ids, evidence, statements) is written as
 *   text (textContent), never as HTML.
 *
 * No build step and no library: the plot is SVG drawn below.
 */
"use strict";

(function () {
  const TOKEN_KEY = "kb-expect.token";
  const SVG_NS = "http://www.w3.org/2000/svg";
  const SCENES_EVERY_MS = 2000;     // how often the scene list is refreshed
  const CHECK_GAP_MS = 250;         // the least time between two GET /check of one scene
  const MAX_POINTS = 20000;         // the plot keeps this many latest validations
  const STATUS_WORDS = {unready: "not ready", stale: "stale", failed: "failed",
                        invalid: "not validated"};

  // ---------------------------------------------------------------- small helpers

  const $ = (id) => document.getElementById(id);

  /** An element with a class and text (text, never HTML). */
  function el(tag, className, text) {
    const node = document.createElement(tag);
    if (className) node.className = className;
    if (text !== undefined && text !== null) node.textContent = String(text);
    return node;
  }

  function svg(tag, attrs) {
    const node = document.createElementNS(SVG_NS, tag);
    for (const [key, value] of Object.entries(attrs || {})) node.setAttribute(key, String(value));
    return node;
  }

  const sleep = (ms, signal) => new Promise((resolve) => {
    const timer = setTimeout(resolve, ms);
    if (signal) signal.addEventListener("abort", () => { clearTimeout(timer); resolve(); },
                                        {once: true});
  });

  /** A normality as read: "?" when unknown (null), never 0; below 1 never rounds up to 1. */
  function formatNormality(n) {
    if (n === null || n === undefined || Number.isNaN(n)) return "?";
    if (n >= 1) return "1.00";
    return (Math.floor(n * 100) / 100).toFixed(2);
  }

  /** The colour of a normality: red (0) through amber to green (1); grey when unknown.
   * The hue follows n to the 6th power, so that a drop from 1 shows: 0.95 is already
   * yellow-green, 0.85 amber, 0.7 orange-red. */
  function normalityColour(n) {
    if (n === null || n === undefined || Number.isNaN(n)) return "var(--unknown)";
    const hue = Math.round(Math.max(0, Math.min(1, n)) ** 6 * 130);
    return `hsl(${hue} 62% 42%)`;
  }

  function badge(n, extraClass) {
    const node = el("span", "badge" + (extraClass ? " " + extraClass : ""), formatNormality(n));
    node.style.backgroundColor = normalityColour(n);
    node.title = (n === null || n === undefined) ? "unknown: not validated" : `normality ${n}`;
    if (n === null || n === undefined) node.classList.add("unknown");
    return node;
  }

  function chip(text, className) {
    return el("span", "chip" + (className ? " " + className : ""), text);
  }

  function formatTime(t) {
    if (t === null || t === undefined || Number.isNaN(t)) return "?";
    const abs = Math.abs(t);
    const digits = abs >= 1000 ? 0 : abs >= 100 ? 1 : abs >= 10 ? 2 : 3;
    return `${Number(t).toFixed(digits)} s`;
  }

  function showMessage(text) {
    const box = $("message");
    if (!text) { box.hidden = true; box.textContent = ""; return; }
    box.textContent = text;
    box.hidden = false;
  }

  function setConnection(state, text) {
    const node = $("conn");
    node.dataset.state = state;
    node.textContent = text;
  }

  // ---------------------------------------------------------------- the token

  class AuthError extends Error {}
  class ApiError extends Error {
    constructor(status, message) { super(message); this.status = status; }
  }

  let tokenPrompt = null;   // the pending question, so that many 401s ask once

  function token() { return sessionStorage.getItem(TOKEN_KEY); }

  /** Ask for the token (once for any number of callers); resolves when one is entered. */
  function askToken(reason) {
    if (reason) {
      $("token-error").textContent = reason;
      $("token-error").hidden = false;
    } else {
      $("token-error").hidden = true;
    }
    if (tokenPrompt) return tokenPrompt;
    sessionStorage.removeItem(TOKEN_KEY);
    setConnection("idle", "waiting for the token");
    $("gate").hidden = false;
    const input = $("token");
    input.value = "";
    input.focus();
    tokenPrompt = new Promise((resolve) => {
      const form = $("token-form");
      function submitted(event) {
        event.preventDefault();
        const value = input.value.trim();
        if (!value) return;
        form.removeEventListener("submit", submitted);
        sessionStorage.setItem(TOKEN_KEY, value);
        $("gate").hidden = true;
        tokenPrompt = null;
        resolve(value);
      }
      form.addEventListener("submit", submitted);
    });
    return tokenPrompt;
  }

  /** fetch() on the API with the token; a 401 asks for the token again and retries. */
  async function api(path, options) {
    const opts = Object.assign({}, options);
    for (;;) {
      let value = token();
      if (!value) value = await askToken();
      const headers = new Headers(opts.headers || {});
      headers.set("Authorization", `Bearer ${value}`);
      if (!headers.has("Accept")) headers.set("Accept", "application/json");
      const response = await fetch(new URL(path, document.baseURI),
                                   Object.assign({}, opts, {headers, cache: "no-store"}));
      if (response.status === 401) {
        await askToken("The service refused that token (401). Enter it again.");
        continue;
      }
      if (!response.ok) {
        let text = `${response.status} ${response.statusText}`;
        try {
          const body = await response.json();
          if (body && typeof body.error === "string") text = body.error;
        } catch (_) { /* not JSON: keep the status line */ }
        throw new ApiError(response.status, text);
      }
      return response;
    }
  }

  async function getJSON(path) {
    const response = await api(path);
    return response.json();
  }

  const scenePath = (id, rest) => `scenes/${encodeURIComponent(id)}${rest || ""}`;

  // ---------------------------------------------------------------- the state

  const state = {
    scenes: [],          // as GET /scenes gives them
    selected: null,      // the id of the scene shown
    points: new Map(),   // t -> {t, normality, violations}: the plot's validations
    alerts: new Map(),   // "t|node|state" -> alert
    lastSeq: null,       // the last snapshot's sequence: the stream resumes after it
    stream: null,        // the AbortController of the scene's stream
    check: {inFlight: false, again: false, last: 0},
    lastCheck: null,     // the last GET /check answer, to redraw the tree without asking
    open: new Map(),     // a tree node's path -> open or not, as the user left it
  };

  // ---------------------------------------------------------------- scenes

  function sceneList(body) {
    if (Array.isArray(body)) return body;
    if (body && Array.isArray(body.scenes)) return body.scenes;
    return [];
  }

  function worldName(world) {
    if (typeof world === "string") return world;
    if (world && typeof world.name === "string") return world.name;
    return "";
  }

  async function refreshScenes() {
    try {
      state.scenes = sceneList(await getJSON("scenes"));
      renderScenes();
      showMessage("");
      if (state.selected === null && state.scenes.length) {
        const wanted = sceneFromHash();
        const known = state.scenes.find((s) => s.id === wanted);
        selectScene(known ? known.id : state.scenes[0].id);
      }
    } catch (error) {
      if (error instanceof TypeError) showMessage("The service does not answer: " + error.message);
      else showMessage(error.message);
    }
  }

  function renderScenes() {
    const list = $("scenes");
    list.replaceChildren();
    $("scene-count").textContent = state.scenes.length ? String(state.scenes.length) : "";
    $("no-scenes").hidden = state.scenes.length > 0;
    for (const scene of state.scenes) {
      const item = el("li");
      const button = el("button", "scene-item");
      button.type = "button";
      button.dataset.sceneId = scene.id;
      if (scene.id === state.selected) {
        button.classList.add("selected");
        button.setAttribute("aria-current", "true");
      }
      const top = el("span", "scene-item-top");
      top.append(el("span", "scene-id", scene.id), badge(scene.normality));
      const bottom = el("span", "scene-item-meta");
      const name = worldName(scene.world);
      bottom.textContent = [name, scene.t !== undefined ? "t = " + formatTime(scene.t) : ""]
        .filter(Boolean).join(" · ");
      button.append(top, bottom);
      button.addEventListener("click", () => selectScene(scene.id));
      item.append(button);
      list.append(item);
    }
  }

  function sceneFromHash() {
    const match = /^#\/scenes\/(.+)$/.exec(location.hash);
    if (!match) return null;
    try { return decodeURIComponent(match[1]); } catch (_) { return null; }
  }

  async function selectScene(id) {
    if (state.stream) state.stream.abort();
    state.selected = id;
    state.points = new Map();
    state.alerts = new Map();
    state.lastSeq = null;
    state.open = new Map();
    state.lastCheck = null;
    history.replaceState(null, "", "#/scenes/" + encodeURIComponent(id));
    renderScenes();
    $("scene-empty").hidden = true;
    $("scene-body").hidden = false;
    $("scene-title").textContent = id;
    $("scene-meta").replaceChildren();
    $("scene-normality").textContent = "?";
    $("violations").replaceChildren();
    $("tree").replaceChildren();
    drawPlot();

    const controller = new AbortController();
    state.stream = controller;
    try {
      const scene = await getJSON(scenePath(id));
      if (controller.signal.aborted) return;
      renderSceneHead(scene);
      const lines = await getJSON(scenePath(id, "/history"));
      if (controller.signal.aborted) return;
      for (const line of historyLines(lines)) addSnapshot(line, false);
      drawPlot();
    } catch (error) {
      if (controller.signal.aborted) return;
      showMessage(error.message);
    }
    refreshCheck();
    streamScene(id, controller.signal);
  }

  function historyLines(body) {
    if (Array.isArray(body)) return body;
    if (body && Array.isArray(body.lines)) return body.lines;
    if (body && Array.isArray(body.history)) return body.history;
    return [];
  }

  function renderSceneHead(scene) {
    const meta = $("scene-meta");
    meta.replaceChildren();
    const name = worldName(scene.world);
    if (name) meta.append(el("span", "meta-item", "world " + name));
    const sources = Array.isArray(scene.sources) ? scene.sources : [];
    const chips = el("span", "meta-item chips");
    for (const source of sources) chips.append(chip(source, "source"));
    if (!sources.length) chips.append(chip("every source", "source"));
    meta.append(chips);
    setHeadline(scene.normality, scene.t);
  }

  function setHeadline(normality, t) {
    const big = $("scene-normality");
    big.textContent = formatNormality(normality);
    big.style.color = normalityColour(normality);
    big.classList.toggle("unknown", normality === null || normality === undefined);
    if (t !== undefined) $("scene-time").textContent = "t = " + formatTime(t);
  }

  // ---------------------------------------------------------------- check: tree, violations

  /** GET /check now, or as soon as the one in flight ends: at most one in flight, and
   * never more often than every CHECK_GAP_MS however fast the snapshots come. */
  async function refreshCheck() {
    const gate = state.check;
    if (gate.inFlight) { gate.again = true; return; }
    gate.inFlight = true;
    const id = state.selected;
    try {
      const wait = gate.last + CHECK_GAP_MS - Date.now();
      if (wait > 0) await sleep(wait);
      gate.last = Date.now();
      gate.again = false;
      const check = await getJSON(scenePath(id, "/check"));
      if (id === state.selected) renderCheck(check);
    } catch (error) {
      if (id === state.selected) showMessage(error.message);
    } finally {
      gate.inFlight = false;
    }
    if (gate.again) refreshCheck();
  }

  function renderCheck(check) {
    state.lastCheck = check;
    setHeadline(check.normality, check.time);
    renderViolations(Array.isArray(check.violations) ? check.violations : []);
    renderTree(check.tree);
  }

  function renderViolations(violations) {
    const list = $("violations");
    list.replaceChildren();
    $("violation-count").textContent = String(violations.length);
    $("no-violations").hidden = violations.length > 0;
    for (const v of violations) {
      const item = el("li", "violation");
      item.dataset.id = v.id;
      const head = el("div", "violation-head");
      head.append(badge(v.normality), el("span", "statement", v.statement),
                  chip(v.source, "source"));
      const id = el("div", "expectation-id", v.id);
      const evidence = el("div", "evidence", v.evidence);
      item.append(head, id, evidence);
      if (Array.isArray(v.path) && v.path.length > 1) {
        item.append(el("div", "path", v.path.slice(1, -1).join(" › ")));
      }
      list.append(item);
    }
  }

  function renderTree(root) {
    const box = $("tree");
    box.replaceChildren();
    if (!root) return;
    const onlyProblems = $("problems-only").checked;
    box.append(treeNode(root, [], 0, onlyProblems));
  }

  function isProblem(node) {
    return node.normality === null || node.normality === undefined || node.normality < 1;
  }

  function treeNode(node, parents, depth, onlyProblems) {
    const path = parents.concat([node.name]);
    const key = path.join("/");
    if (node.kind !== "category") return leaf(node);
    const details = el("details", "category");
    details.dataset.path = key;
    const remembered = state.open.get(key);
    details.open = remembered !== undefined ? remembered
      : depth === 0 || (node.normality !== null && node.normality < 1);
    details.addEventListener("toggle", () => state.open.set(key, details.open));
    const summary = el("summary", "node-row");
    summary.append(badge(node.normality), el("span", "node-name", node.name));
    const children = Array.isArray(node.children) ? node.children : [];
    const count = el("span", "node-count muted small", expectationCount(countLeaves(node)));
    summary.append(count);
    if (node.unknown) summary.append(chip(`${node.unknown} unknown`, "unknown-chip"));
    const sources = el("span", "chips");
    for (const source of node.sources || []) sources.append(chip(source, "source"));
    summary.append(sources);
    if (node.combiner) summary.append(el("span", "combiner muted small", node.combiner));
    details.append(summary);
    const body = el("div", "children");
    for (const child of children) {
      if (onlyProblems && !isProblem(child)) continue;
      body.append(treeNode(child, path, depth + 1, onlyProblems));
    }
    details.append(body);
    return details;
  }

  const expectationCount = (n) => n === 1 ? "1 expectation" : `${n} expectations`;

  function countLeaves(node) {
    if (node.kind !== "category") return 1;
    return (node.children || []).reduce((sum, child) => sum + countLeaves(child), 0);
  }

  function leaf(node) {
    const row = el("div", "leaf");
    row.dataset.id = node.id || node.name;
    const head = el("div", "node-row");
    head.append(badge(node.normality), el("span", "statement", node.statement || node.name));
    if (node.source) head.append(chip(node.source, "source"));
    if (node.type) head.append(el("span", "muted small", node.type));
    if (node.status && node.status !== "valid") {
      head.append(chip(STATUS_WORDS[node.status] || node.status, "status"));
    }
    row.append(head);
    if (node.id) row.append(el("div", "expectation-id", node.id));
    if (node.evidence) row.append(el("div", "evidence", node.evidence));
    return row;
  }

  function setAllOpen(open) {
    for (const details of $("tree").querySelectorAll("details")) {
      details.open = open;
      state.open.set(details.dataset.path, open);
    }
  }

  // ---------------------------------------------------------------- the stream

  /** Read the scene's Server-Sent Events until `signal` aborts, reconnecting after a drop
   * with Last-Event-ID (the last snapshot's sequence), so the history fills the gap. */
  async function streamScene(id, signal) {
    let failures = 0;
    let retryMs = 1000;
    while (!signal.aborted) {
      setConnection("connecting", failures ? "reconnecting…" : "connecting…");
      try {
        const headers = {Accept: "text/event-stream"};
        if (state.lastSeq !== null) headers["Last-Event-ID"] = String(state.lastSeq);
        const response = await api(scenePath(id, "/stream"), {headers, signal});
        setConnection("live", "live");
        failures = 0;
        await readEvents(response.body, signal, (event) => {
          if (event.retry !== undefined) retryMs = event.retry;
          if (event.data !== null) dispatch(id, event);
        });
        if (signal.aborted) return;
      } catch (error) {
        if (signal.aborted) return;
        if (error instanceof ApiError && error.status === 404) {
          setConnection("offline", "scene gone");
          showMessage(error.message);
          state.selected = null;
          refreshScenes();
          return;
        }
      }
      failures += 1;
      const wait = Math.min(15000, retryMs * Math.min(8, 2 ** (failures - 1)));
      setConnection("offline", `stream lost: retrying in ${Math.round(wait / 1000)} s`);
      await sleep(wait, signal);
    }
  }

  /** Parse an event stream (the WHATWG rules: fields up to ':', a space after it dropped,
   * data lines joined by newlines, a blank line dispatching, ':' lines comments). */
  async function readEvents(body, signal, onEvent) {
    const reader = body.getReader();
    signal.addEventListener("abort", () => reader.cancel().catch(() => {}), {once: true});
    const decoder = new TextDecoder("utf-8");
    let buffer = "";
    let event = {type: "message", data: null, id: null};
    for (;;) {
      const {value, done} = await reader.read();
      if (done) return;
      buffer += decoder.decode(value, {stream: true});
      let start = 0;
      for (;;) {
        const match = /\r\n|\r|\n/g;
        match.lastIndex = start;
        const found = match.exec(buffer);
        // a lone "\r" at the end may be half of "\r\n": wait for the next chunk
        if (!found || (found[0] === "\r" && found.index === buffer.length - 1)) break;
        const line = buffer.slice(start, found.index);
        start = found.index + found[0].length;
        if (line === "") {
          if (event.data !== null || event.retry !== undefined) onEvent(event);
          event = {type: "message", data: null, id: null};
          continue;
        }
        if (line.startsWith(":")) continue;
        const colon = line.indexOf(":");
        const field = colon < 0 ? line : line.slice(0, colon);
        let text = colon < 0 ? "" : line.slice(colon + 1);
        if (text.startsWith(" ")) text = text.slice(1);
        if (field === "data") event.data = event.data === null ? text : event.data + "\n" + text;
        else if (field === "event") event.type = text;
        else if (field === "id" && !text.includes("\0")) event.id = text;
        else if (field === "retry" && /^\d+$/.test(text)) event.retry = Number(text);
      }
      buffer = buffer.slice(start);
    }
  }

  function dispatch(sceneId, event) {
    if (sceneId !== state.selected) return;
    let data;
    try { data = JSON.parse(event.data); } catch (_) { return; }
    if (event.id !== null && /^\d+$/.test(event.id)) state.lastSeq = Number(event.id);
    if (event.type === "snapshot") {
      if (data && Number.isInteger(data.seq)) state.lastSeq = Math.max(state.lastSeq || 0, data.seq);
      addSnapshot(data, true);
    } else if (event.type === "alert") {
      addAlert(data);
      schedulePlot();
    }
  }

  function addSnapshot(line, live) {
    if (!line || typeof line.t !== "number") return;
    const violations = Array.isArray(line.violations) ? line.violations.length : null;
    state.points.set(line.t, {t: line.t, normality: line.normality, violations});
    if (state.points.size > MAX_POINTS) {  // a Map iterates in insertion order
      state.points.delete(state.points.keys().next().value);
    }
    for (const alert of line.alerts || []) addAlert(alert);
    if (!live) return;
    setHeadline(line.normality, line.t);
    const scene = state.scenes.find((s) => s.id === state.selected);
    if (scene) {
      scene.normality = line.normality;
      scene.t = line.t;
    }
    schedulePlot();
    refreshCheck();
  }

  function addAlert(alert) {
    if (!alert || typeof alert.t !== "number") return;
    state.alerts.set(`${alert.t}|${alert.node}|${alert.state}`, alert);
  }

  // ---------------------------------------------------------------- the plot

  let plotQueued = false;
  function schedulePlot() {
    if (plotQueued) return;
    plotQueued = true;
    requestAnimationFrame(() => { plotQueued = false; drawPlot(); renderScenes(); });
  }

  /** "Nice" axis ticks over [lo, hi]: steps of 1, 2 or 5 times a power of ten. */
  function ticks(lo, hi, count) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / count;
    const power = 10 ** Math.floor(Math.log10(raw));
    const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw) || raw;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
      out.push(Math.round(v / step) * step);
    }
    return out;
  }

  function drawPlot() {
    const plot = $("plot");
    const width = Math.max(320, Math.round(plot.getBoundingClientRect().width) || 800);
    const height = 220;
    const m = {left: 44, right: 14, top: 12, bottom: 28};
    plot.setAttribute("viewBox", `0 0 ${width} ${height}`);
    plot.setAttribute("height", String(height));
    plot.replaceChildren();

    const points = Array.from(state.points.values()).sort((a, b) => a.t - b.t);
    const alerts = Array.from(state.alerts.values()).sort((a, b) => a.t - b.t);
    plot.dataset.points = String(points.length);
    plot.dataset.alerts = String(alerts.length);

    const times = points.map((p) => p.t).concat(alerts.map((a) => a.t));
    let t0 = times.length ? Math.min(...times) : 0;
    let t1 = times.length ? Math.max(...times) : 1;
    if (t1 - t0 < 1e-9) { t0 -= 0.5; t1 += 0.5; }
    const pad = (t1 - t0) * 0.02;
    t1 += pad;
    // the normality axis: from a tenth below the lowest normality seen (a range of 0.2 at
    // least) up to 1, so that small drops show; the labels say where it starts
    const known = points.map((p) => p.normality).filter((n) => typeof n === "number");
    const lowest = known.length ? Math.min(...known) : 0;
    const y0 = Math.max(0, Math.min(0.8, Math.floor((lowest - 0.02) * 10) / 10));
    const x = (t) => m.left + (t - t0) / (t1 - t0) * (width - m.left - m.right);
    const y = (n) => m.top + (1 - (n - y0) / (1 - y0)) * (height - m.top - m.bottom);
    plot.dataset.lowest = String(y0);

    const axes = svg("g", {class: "axes"});
    for (const n of ticks(y0, 1, 4)) {
      axes.append(svg("line", {x1: m.left, x2: width - m.right, y1: y(n), y2: y(n),
                               class: n === y0 || n === 1 ? "grid strong" : "grid"}));
      const label = svg("text", {x: m.left - 6, y: y(n) + 4, class: "tick", "text-anchor": "end"});
      label.textContent = n.toFixed(2);
      axes.append(label);
    }
    const timeTicks = ticks(t0, t1, Math.max(2, Math.floor(width / 110)));
    const step = timeTicks.length > 1 ? timeTicks[1] - timeTicks[0] : 1;
    const digits = Math.max(0, Math.min(6, -Math.floor(Math.log10(step) + 1e-9)));
    for (const t of timeTicks) {
      if (t < t0 || t > t1) continue;
      axes.append(svg("line", {x1: x(t), x2: x(t), y1: height - m.bottom, y2: height - m.bottom + 4,
                               class: "grid strong"}));
      const label = svg("text", {x: x(t), y: height - 8, class: "tick", "text-anchor": "middle"});
      label.textContent = `${t.toFixed(digits)} s`;
      axes.append(label);
    }
    plot.append(axes);

    if (!points.length) {
      const text = svg("text", {x: width / 2, y: height / 2, class: "plot-empty",
                                "text-anchor": "middle"});
      text.textContent = "waiting for the first validation";
      plot.append(text);
      return;
    }

    // unknown stretches: grey bands from an unknown validation to the next one
    const bands = svg("g", {class: "unknown-bands"});
    // the line: a step (the normality holds until the next validation), broken where unknown
    let d = "";
    let drawing = false;
    points.forEach((p, i) => {
      const next = i + 1 < points.length ? points[i + 1].t : t1;
      if (p.normality === null || p.normality === undefined) {
        bands.append(svg("rect", {x: x(p.t), y: m.top, width: Math.max(2, x(next) - x(p.t)),
                                  height: height - m.top - m.bottom, class: "unknown-band"}));
        drawing = false;
        return;
      }
      d += (drawing ? `V${y(p.normality).toFixed(1)}` : `M${x(p.t).toFixed(1)},${y(p.normality).toFixed(1)}`);
      d += `H${x(next).toFixed(1)}`;
      drawing = true;
    });
    plot.append(bands);
    plot.append(svg("path", {d, class: "normality-line"}));

    const dots = svg("g", {class: "dots"});
    if (points.length <= 400) {
      for (const p of points) {
        if (p.normality === null || p.normality === undefined) continue;
        const dot = svg("circle", {cx: x(p.t), cy: y(p.normality), r: 3, class: "pt"});
        dot.style.fill = normalityColour(p.normality);
        dots.append(dot);
      }
    }
    plot.append(dots);

    const marks = svg("g", {class: "alerts"});
    for (const a of alerts) {
      const cls = a.state === "cleared" ? "alert cleared" : "alert raised";
      const g = svg("g", {class: cls});
      g.append(svg("line", {x1: x(a.t), x2: x(a.t), y1: m.top, y2: height - m.bottom}));
      const px = x(a.t);
      g.append(svg("path", {d: `M${px - 5},${m.top - 2}L${px + 5},${m.top - 2}L${px},${m.top + 6}Z`}));
      const title = svg("title");
      title.textContent = `alert ${a.state} at t = ${formatTime(a.t)}: ${a.kind} ${a.node}` +
        ` (normality ${formatNormality(a.normality)})`;
      g.append(title);
      marks.append(g);
    }
    plot.append(marks);

    const cursor = svg("line", {class: "cursor", y1: m.top, y2: height - m.bottom, x1: -10, x2: -10});
    plot.append(cursor);
    plot.onmousemove = (event) => {
      const box = plot.getBoundingClientRect();
      const px = (event.clientX - box.left) * width / box.width;
      const t = t0 + (px - m.left) / (width - m.left - m.right) * (t1 - t0);
      let best = points[0];
      for (const p of points) { if (p.t <= t) best = p; else break; }
      cursor.setAttribute("x1", String(x(best.t)));
      cursor.setAttribute("x2", String(x(best.t)));
      const readout = $("plot-readout");
      readout.textContent = `t = ${formatTime(best.t)} · normality ${formatNormality(best.normality)}` +
        (best.violations !== null ? ` · ${best.violations} violated` : "");
      readout.hidden = false;
    };
    plot.onmouseleave = () => {
      $("plot-readout").hidden = true;
      cursor.setAttribute("x1", "-10");
      cursor.setAttribute("x2", "-10");
    };
  }

  // ---------------------------------------------------------------- start

  async function start() {
    $("forget").addEventListener("click", () => {
      sessionStorage.removeItem(TOKEN_KEY);
      askToken().then(refreshScenes);
    });
    $("expand-all").addEventListener("click", () => setAllOpen(true));
    $("collapse-all").addEventListener("click", () => setAllOpen(false));
    $("problems-only").addEventListener("change", () => {
      if (state.lastCheck) renderTree(state.lastCheck.tree);
    });
    window.addEventListener("resize", schedulePlot);
    window.addEventListener("hashchange", () => {
      const wanted = sceneFromHash();
      if (wanted !== null && wanted !== state.selected) selectScene(wanted);
    });
    try {
      const health = await (await fetch(new URL("health", document.baseURI))).json();
      if (health && health.version) $("version").textContent = "v" + health.version;
    } catch (_) { /* the list below says when the service does not answer */ }
    if (!token()) await askToken();
    await refreshScenes();
    setInterval(refreshScenes, SCENES_EVERY_MS);
  }

  start();
})();
