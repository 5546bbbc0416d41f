// mustpass console: draw a graph, pick start / end / waypoints by clicking, plan a
// mission, block edges and watch it replan. Talks to the JSON API of `mustpass serve`.
"use strict";

const SVGNS = "http://www.w3.org/2000/svg";
const BIG_NODES = 3000;   // above: draw only the nodes that matter, click picks the nearest
const BIG_EDGES = 6000;   // above: all edges in one path, click picks the nearest
const LABELS = 200;       // node ids drawn up to this many nodes

const $ = (id) => document.getElementById(id);
const S = {
  graph: null,            // GET /graphs/{name}
  nodes: new Map(),       // id -> {id, x, y, label, px, py, el}
  edges: [],              // {u, v, w, key, el}
  blocked: new Set(),     // edge keys blocked before the first plan
  mission: null,          // the mission object of the API
  pending: 0,
};

// ------------------------------------------------------------------ API

function token() { return $("token").value.trim(); }

async function api(method, path, body) {
  const headers = { "Accept": "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (token()) headers["Authorization"] = "Bearer " + token();
  busy(+1);
  try {
    const r = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
    const text = await r.text();
    const data = text ? JSON.parse(text) : null;
    if (!r.ok) {
      const why = data && data.detail ? data.detail : r.statusText;
      throw new Error(r.status === 401 ? why + " (enter the server's token above)" : why);
    }
    return data;
  } finally {
    busy(-1);
  }
}

function busy(d) {
  S.pending += d;
  document.body.dataset.state = S.pending > 0 ? "busy" : "idle";
  $("plan").disabled = S.pending > 0;
}

function showError(e) { $("error").textContent = e ? String(e.message || e) : ""; }

// ------------------------------------------------------------------ graph and drawing

function edgeKey(u, v) {
  if (S.graph && S.graph.directed) return u + ">" + v;
  return u < v ? u + "|" + v : v + "|" + u;
}

async function loadGraphs() {
  const graphs = await api("GET", "/graphs");
  const sel = $("graph");
  sel.innerHTML = "";
  for (const g of graphs) {
    const o = document.createElement("option");
    o.value = g.name;
    o.textContent = `${g.name} (${g.nodes} nodes${g.directed ? ", directed" : ""})`;
    sel.appendChild(o);
  }
  const wanted = new URLSearchParams(location.search).get("graph");
  if (wanted && graphs.some((g) => g.name === wanted)) sel.value = wanted;
  if (graphs.length) await loadGraph(sel.value);
}

let loadSeq = 0;  // only the latest graph request is applied: an older one that answers late is dropped

async function loadGraph(name) {
  const mine = ++loadSeq;
  const g = await api("GET", "/graphs/" + encodeURIComponent(name));
  if (mine !== loadSeq) return;
  S.graph = g;
  S.mission = null;
  S.blocked = new Set();
  S.nodes = new Map(g.node_list.map((n) => [n.id, { ...n }]));
  S.edges = g.edge_list.map(([u, v, w]) => ({ u, v, w, key: edgeKey(u, v) }));
  for (const id of ["start", "end", "mandatory"]) $(id).value = "";
  showMission(null);
  draw();
  $("hint").textContent = `${g.nodes} nodes, ${g.edges} edges, ${g.coordinates === "file" ? "file coordinates" : "layout"}`;
}

function project() {
  const svg = $("map");
  const box = svg.getBoundingClientRect();
  const W = Math.max(box.width, 100), H = Math.max(box.height, 100), pad = 28;
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  const k = S.graph.aspect || 1;
  for (const n of S.nodes.values()) {
    const y = n.y * k;
    x0 = Math.min(x0, n.x); x1 = Math.max(x1, n.x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  const sx = (W - 2 * pad) / ((x1 - x0) || 1), sy = (H - 2 * pad) / ((y1 - y0) || 1);
  const s = Math.min(sx, sy);
  const ox = pad + ((W - 2 * pad) - s * (x1 - x0)) / 2, oy = pad + ((H - 2 * pad) - s * (y1 - y0)) / 2;
  for (const n of S.nodes.values()) {
    n.px = ox + (n.x - x0) * s;
    n.py = oy + (y1 - n.y * k) * s;   // north up
  }
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
}

function el(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [a, v] of Object.entries(attrs)) e.setAttribute(a, v);
  if (parent) parent.appendChild(e);
  return e;
}

function draw() {
  if (!S.graph) return;
  project();
  const edges = $("edges"), nodes = $("nodes"), labels = $("labels");
  edges.innerHTML = ""; nodes.innerHTML = ""; labels.innerHTML = "";
  const big = S.nodes.size > BIG_NODES;
  if (S.edges.length > BIG_EDGES) {
    const d = S.edges.map((e) => {
      const a = S.nodes.get(e.u), b = S.nodes.get(e.v);
      return `M${a.px.toFixed(1)} ${a.py.toFixed(1)}L${b.px.toFixed(1)} ${b.py.toFixed(1)}`;
    }).join("");
    el("path", { d, class: "edges-path" }, edges);
    for (const e of S.edges) e.el = null;
  } else {
    for (const e of S.edges) {
      const a = S.nodes.get(e.u), b = S.nodes.get(e.v);
      // a group: the visible line, and a wide transparent one on top that takes the clicks
      e.el = el("g", { class: "edge", "data-u": e.u, "data-v": e.v, "data-edge": e.key }, edges);
      el("line", { x1: a.px, y1: a.py, x2: b.px, y2: b.py, class: "line" }, e.el);
      el("line", { x1: a.px, y1: a.py, x2: b.px, y2: b.py, class: "hit" }, e.el);
      const t = el("title", {}, e.el);
      t.textContent = `${e.u} - ${e.v}: ${e.w}`;
      e.el.addEventListener("click", (ev) => { ev.stopPropagation(); onEdge(e); });
    }
  }
  for (const n of S.nodes.values()) {
    n.el = null;
    if (big) continue;
    n.el = el("circle", { cx: n.px, cy: n.py, r: 7, class: "node", "data-node": n.id }, nodes);
    const t = el("title", {}, n.el);
    t.textContent = n.label ? `${n.id}: ${n.label}` : n.id;
    n.el.addEventListener("click", (ev) => { ev.stopPropagation(); onNode(n.id); });
    if (S.nodes.size <= LABELS) {
      const lab = el("text", { x: n.px + 9, y: n.py - 7, class: "label" }, labels);
      lab.textContent = n.id;
    }
  }
  paint();
}

function pathD(ids) {
  return ids.map((id, i) => {
    const n = S.nodes.get(id);
    return `${i ? "L" : "M"}${n.px.toFixed(1)} ${n.py.toFixed(1)}`;
  }).join("");
}

// Colours and the walk, from the inputs and the mission.
function paint() {
  if (!S.graph) return;
  const plan = S.mission && S.mission.plan;
  const walk = plan && plan.path && plan.path.length ? plan.path : [];
  const walkEl = $("walk");
  walkEl.setAttribute("d", walk.length > 1 ? pathD(walk) : "");
  walkEl.dataset.path = walk.join(",");
  const on = new Set(walk);
  const start = $("start").value.trim(), end = $("end").value.trim() || start;
  const wps = new Set(waypoints());
  const big = S.nodes.size > BIG_NODES;
  if (big) {  // draw only the nodes that matter
    const nodes = $("nodes");
    nodes.innerHTML = "";
    for (const id of new Set([start, end, ...wps])) {
      const n = S.nodes.get(id);
      if (n) n.el = el("circle", { cx: n.px, cy: n.py, r: 6, class: "node", "data-node": n.id }, nodes);
    }
  }
  for (const n of S.nodes.values()) {
    if (!n.el) continue;
    const cls = ["node"];
    if (on.has(n.id)) cls.push("on-walk");
    if (wps.has(n.id)) cls.push("waypoint");
    if (n.id === end) cls.push("end");
    if (n.id === start) cls.push("start");
    n.el.setAttribute("class", cls.join(" "));
  }
  const blocked = currentBlocked();
  for (const e of S.edges) {
    if (e.el) e.el.setAttribute("class", blocked.has(e.key) ? "edge blocked" : "edge");
  }
  $("blocked").textContent = blocked.size ? [...blocked].map((k) => k.replace(/[|>]/, S.graph.directed ? " \u2192 " : " \u2013 ")).join(", ") : "none";
}

function currentBlocked() {
  if (!S.mission) return S.blocked;
  return new Set(S.mission.blocked.map(([u, v]) => edgeKey(u, v)));
}

function waypoints() {
  return $("mandatory").value.split(",").map((s) => s.trim()).filter((s) => s.length);
}

// ------------------------------------------------------------------ interaction

function mode() { return document.querySelector('input[name="mode"]:checked').value; }

async function onNode(id) {
  showError(null);
  const m = mode();
  if (m === "start" || m === "end") {
    $(m).value = id;
    paint();
    return;
  }
  const list = waypoints();
  const i = list.indexOf(id);
  if (i >= 0) list.splice(i, 1); else list.push(id);
  $("mandatory").value = list.join(",");
  if (S.mission) {  // a live mission replans at once
    const pending = S.mission.waypoints.includes(id);
    if (i >= 0 && !pending) { paint(); return; }
    await event({ type: i >= 0 ? "remove_waypoint" : "add_waypoint", node: id });
  } else {
    paint();
  }
}

async function onEdge(e) {
  showError(null);
  if (!S.mission) {
    if (S.blocked.has(e.key)) S.blocked.delete(e.key); else S.blocked.add(e.key);
    paint();
    return;
  }
  await event({ type: currentBlocked().has(e.key) ? "unblock" : "block", u: e.u, v: e.v });
}

function nearest(px, py) {
  let best = null, bd = 10 * 10;
  for (const n of S.nodes.values()) {
    const d = (n.px - px) ** 2 + (n.py - py) ** 2;
    if (d < bd) { bd = d; best = { node: n.id }; }
  }
  if (best) return best;
  bd = 6 * 6;
  for (const e of S.edges) {
    const a = S.nodes.get(e.u), b = S.nodes.get(e.v);
    const dx = b.px - a.px, dy = b.py - a.py, L = dx * dx + dy * dy || 1;
    const t = Math.max(0, Math.min(1, ((px - a.px) * dx + (py - a.py) * dy) / L));
    const d = (a.px + t * dx - px) ** 2 + (a.py + t * dy - py) ** 2;
    if (d < bd) { bd = d; best = { edge: e }; }
  }
  return best;
}

function onMapClick(ev) {
  if (!S.graph) return;
  const svg = $("map");
  const pt = svg.createSVGPoint();
  pt.x = ev.clientX; pt.y = ev.clientY;
  const p = pt.matrixTransform(svg.getScreenCTM().inverse());
  const hit = nearest(p.x, p.y);
  if (hit && hit.node !== undefined) onNode(hit.node);
  else if (hit) onEdge(hit.edge);
}

async function plan() {
  showError(null);
  const body = {
    graph: S.graph.name,
    start: $("start").value.trim(),
    mandatory: waypoints(),
    solver: $("solver").value,
    blocked: [...currentBlocked()].map((k) => k.split(S.graph.directed ? ">" : "|")),
  };
  const end = $("end").value.trim();
  if (end === "any" && !S.nodes.has("any")) body.open_end = true;
  else if (end) body.end = end;
  try {
    const windows = pairs($("windows").value, "time windows", (v) => {
      const m = /^(-?[\d.]+)\s*-\s*(-?[\d.]+)$/.exec(v);
      if (!m) throw new Error(`time windows: write earliest-latest, not ${JSON.stringify(v)}`);
      return [Number(m[1]), Number(m[2])];
    });
    if (windows) body.time_windows = windows;
    const service = pairs($("service").value, "service times", Number);
    if (service) body.service_time = service;
    const optional = pairs($("optional").value, "optional waypoints", Number);
    if (optional) body.optional = optional;
  } catch (e) { showError(e); return; }
  if ($("objective").value !== "cost") body.objective = $("objective").value;
  const budget = $("budget").value.trim();
  if (budget) body.budget = Number(budget);
  const tl = $("time-limit").value.trim();
  if (tl) body.time_limit = Number(tl);
  if (!body.start) { showError("set a start node: type its id or click it"); return; }
  try {
    if (S.mission) api("DELETE", "/missions/" + S.mission.id).catch(() => {});
    showMission(await api("POST", "/missions", body));
  } catch (e) {
    showError(e);
  }
}

async function event(ev) {
  try {
    showMission(await api("POST", `/missions/${S.mission.id}/events`, ev));
  } catch (e) {
    showError(e);
    paint();
  }
}

// "a:x, b:y" -> {a: parse(x), b: parse(y)}; null when empty.
function pairs(text, what, parse) {
  const out = {};
  for (const item of text.split(",").map((t) => t.trim()).filter(Boolean)) {
    const i = item.indexOf(":");
    if (i < 1) throw new Error(`${what}: write node:value, not ${JSON.stringify(item)}`);
    const value = parse(item.slice(i + 1).trim());
    if (typeof value === "number" && Number.isNaN(value)) throw new Error(`${what}: ${JSON.stringify(item)} is not a number`);
    out[item.slice(0, i).trim()] = value;
  }
  return Object.keys(out).length ? out : null;
}

function showSchedule(m, p) {
  const body = $("schedule").querySelector("tbody");
  body.innerHTML = "";
  const windows = (m && m.constraints && m.constraints.time_windows) || {};
  const optional = (m && m.constraints && m.constraints.optional) || {};
  for (const e of p ? p.schedule : []) {
    const tr = document.createElement("tr");
    const w = windows[e.node];
    const cells = [e.node + (e.node in optional ? " (optional)" : ""), e.index, fmtNumber(e.arrival),
      w ? `[${fmtNumber(w[0])}, ${fmtNumber(w[1])}]` : "-", fmtNumber(e.start), fmtNumber(e.departure)];
    for (const c of cells) { const td = document.createElement("td"); td.textContent = c; tr.appendChild(td); }
    body.appendChild(tr);
  }
  $("schedule").hidden = !(p && p.schedule.length);
  $("objective-value").textContent = p && p.objective !== null ? `${fmtNumber(p.objective)} (${p.objective_kind})` : "-";
  const opt = p ? p.served.filter((v) => v in optional) : [];
  $("optional-served").textContent = opt.length ?
    opt.join(", ") + " (reward " + opt.reduce((a, v) => a + optional[v], 0) + ")" : "-";
}

function fmtNumber(x) { return x === null || x === undefined ? "-" : String(x); }

function showMission(m) {
  S.mission = m;
  const p = m && m.plan;
  $("mission").textContent = m ? m.id.slice(0, 8) : "none";
  $("mission").dataset.id = m ? m.id : "";
  $("status").textContent = p ? p.status : "-";
  $("cost").textContent = p ? fmtNumber(p.cost) : "-";
  $("gap").textContent = p && p.gap !== null ? (100 * p.gap).toFixed(2) + " %" : "-";
  $("time").textContent = p ? (1000 * p.stats.time_s).toFixed(2) + " ms" : "-";
  $("solver-used").textContent = p ? p.solver : "-";
  $("order").textContent = p && p.mandatory_order.length ? p.mandatory_order.join(" \u2192 ") : "-";
  $("path").textContent = p ? p.path.join(",") : "";
  $("message").textContent = p && p.message ? p.message : "";
  $("advance").disabled = !(p && p.path.length > 1);
  showSchedule(m, p);
  const ol = $("replans");
  ol.innerHTML = "";
  for (const r of m ? m.replans : []) {
    const li = document.createElement("li");
    const ev = r.event, what = ev.type === "start" ? "plan" :
      ev.u !== undefined ? `${ev.type} ${ev.u}-${ev.v}${ev.weight !== undefined ? " = " + ev.weight : ""}` :
      ev.type === "advance" ? `advance to ${ev.at !== null ? "step " + ev.at : ev.node}` : `${ev.type} ${ev.node}`;
    li.textContent = `${what} from ${r.from}: ${r.status}, cost ${fmtNumber(r.cost)}, ` +
      `${(1000 * r.time_s).toFixed(1)} ms (${r.solver})`;
    ol.appendChild(li);
  }
  paint();
}

async function advance() {
  showError(null);
  const at = $("advance-at").value.trim();
  if (!S.mission || at === "") { showError("enter the step of the walk the vehicle has reached"); return; }
  await event({ type: "advance", at: Number(at) });
}

// ------------------------------------------------------------------ start-up

function init() {
  const params = new URLSearchParams(location.search);
  $("token").value = params.get("token") || sessionStorage.getItem("mustpass-token") || "";
  // a new token reloads the graphs only while none could be loaded: re-entering it must
  // not wipe the operator's start, end, waypoints and mission
  $("token").addEventListener("change", () => {
    sessionStorage.setItem("mustpass-token", token());
    if (!S.graph) start();
  });
  $("graph").addEventListener("change", () => loadGraph($("graph").value).catch(showError));
  $("plan").addEventListener("click", plan);
  $("advance").addEventListener("click", advance);
  $("map").addEventListener("click", onMapClick);
  for (const id of ["start", "end", "mandatory"]) {
    $(id).addEventListener("input", paint);
    $(id).addEventListener("keydown", (ev) => { if (ev.key === "Enter") plan(); });
  }
  let t = null;
  window.addEventListener("resize", () => { clearTimeout(t); t = setTimeout(draw, 100); });
  start();
}

let starting = null;  // the graph list load in flight: a second start joins it instead of loading again

function start() {
  showError(null);
  if (!starting) starting = loadGraphs().catch(showError).finally(() => { starting = null; });
  return starting;
}

busy(0);
init();
