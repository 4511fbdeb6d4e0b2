// minave view: the page. On connecting, the WebSocket sends {"type": "history"} (the plots
// with their quantities and units, their last 60 s, the gains' units and ranges); then
// {"type": "state"} snapshots (the view's rate, 10 Hz by default) and {"type": "layers"}
// (the path followed now and the last one followed in AUTO, mission, fence, track, about
// once a second); commands go back as JSON ({"op": "param" | "mode" | "arm" | "goto"}).
// The address the view printed carries the run's token (?token=...); the page hands it to the
// WebSocket, without which the view refuses its commands.
// Everything is drawn from the last snapshot: nothing here keeps vehicle state of its own but
// the plots' window (begun from the history) and the console lines already shown.
"use strict";

const INSET_M = 50; // the map's inset: this many metres across, centred on the aircraft
const params = new URLSearchParams(location.search);
const TILE_URL = params.get("tiles"); // e.g. https://tile.openstreetmap.org/{z}/{x}/{y}.png (optional)
const TOKEN = params.get("token") || "";

let state = null, layers = { path: [], auto_path: [], mission: [], fence: [], track: [], guided: null, home_lla: null };
let socket = null, consoleSeen = 0, gainSpecs = {};
window.minave = { // read by tests and the bench
  received: [], state: () => state, layers: () => layers,
  plots: () => plots.map((p) => ({ title: p.series[1].label, ylabel: p.axes[1].label, xlabel: p.axes[0].label,
    points: plotData[0].length, span_s: plotData[0].length ? plotData[0][plotData[0].length - 1] - plotData[0][0] : 0 })),
  inset: () => ({ metres_across: INSET_M, scale_px_per_m: inset.scale, width_px: insetCanvas.width }),
};

// --- the socket ---------------------------------------------------------------------------
function connect() {
  socket = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(TOKEN)}`);
  socket.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.type === "history") {
      startPlots(msg);
      gainSpecs = msg.gain_specs;
      scheduleDraw();
    } else if (msg.type === "state") {
      state = msg;
      renderReadouts(msg); // the numbers at once; the drawing on the next animation frame
      recordPlots(msg);
      const log = window.minave.received;
      log.push([Date.now(), msg.time_boot_ms, msg.roll_deg]);
      if (log.length > 2000) log.splice(0, log.length - 2000);
      scheduleDraw();
    } else if (msg.type === "layers") {
      layers = msg;
      drawMap();
    } else if (msg.type === "reply" && !msg.ok) {
      addConsole({ id: -1, severity: 3, text: `view: ${msg.error}` });
    }
  };
  socket.onclose = () => setTimeout(connect, 1000);
}
function send(cmd) { if (socket && socket.readyState === 1) socket.send(JSON.stringify(cmd)); }

// --- header, banners, buttons ---------------------------------------------------------------
document.querySelectorAll("button[data-mode]").forEach((b) =>
  b.addEventListener("click", () => send({ op: "mode", mode: b.dataset.mode })));
document.getElementById("arm").onclick = () => send({ op: "arm", arm: true });
document.getElementById("disarm").onclick = () => send({ op: "arm", arm: false });

function setText(id, text) { const el = document.getElementById(id); if (el.textContent !== text) el.textContent = text; }

function renderHeader(s) {
  setText("mode", s.mode);
  setText("armed", s.armed ? "ARMED" : "disarmed");
  document.getElementById("armed").className = "pill " + (s.armed ? "ok" : "");
  setText("law", "law " + s.law);
  setText("photos", "photos " + s.photos);
  setText("link", s.link_ok ? "link ok" : "LINK LOST");
  document.getElementById("link").className = "pill " + (s.link_ok ? "ok" : "bad");
  document.getElementById("banner-link").classList.toggle("hidden", s.link_ok);
  const fs = document.getElementById("banner-failsafe");
  fs.classList.toggle("hidden", !s.failsafe);
  setText("banner-failsafe", s.failsafe ? "FAILSAFE: " + s.failsafe : "FAILSAFE");
  document.querySelectorAll("button[data-mode]").forEach((b) => b.classList.toggle("active", b.dataset.mode === s.mode));
}

// --- instruments (SVG) ----------------------------------------------------------------------
const NS = "http://www.w3.org/2000/svg";
function svgEl(parent, tag, attrs) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  parent.appendChild(el);
  return el;
}
function dial(id, lo, hi, ticks, unit) {
  const svg = document.getElementById(id);
  svgEl(svg, "circle", { r: 48, fill: "#0d1219", stroke: "#2f4157" });
  for (let i = 0; i <= ticks; i++) {
    const a = (-135 + 270 * i / ticks) * Math.PI / 180;
    svgEl(svg, "line", { x1: 40 * Math.sin(a), y1: -40 * Math.cos(a), x2: 46 * Math.sin(a), y2: -46 * Math.cos(a), stroke: "#8a97a6" });
    const t = svgEl(svg, "text", { x: 32 * Math.sin(a), y: -32 * Math.cos(a) + 3, fill: "#8a97a6", "font-size": 7, "text-anchor": "middle" });
    t.textContent = Math.round(lo + (hi - lo) * i / ticks);
  }
  svgEl(svg, "text", { y: 20, fill: "#8a97a6", "font-size": 7, "text-anchor": "middle" }).textContent = unit;
  const needle = svgEl(svg, "line", { x1: 0, y1: 0, x2: 0, y2: -42, stroke: "#4fb3ff", "stroke-width": 2.5 });
  return (v) => {
    const f = Math.max(0, Math.min(1, (v - lo) / (hi - lo)));
    needle.setAttribute("transform", `rotate(${-135 + 270 * f})`);
  };
}
const airspeedDial = dial("airspeed", 0, 30, 6, "m/s");
const altDial = dial("altimeter", 0, 200, 8, "m");
const varioDial = dial("vario", -5, 5, 10, "m/s");
const turnDial = dial("turn", -20, 20, 8, "deg/s");

const attitude = (() => {
  const svg = document.getElementById("attitude");
  const clip = svgEl(svgEl(svg, "defs", {}), "clipPath", { id: "att-clip" });
  svgEl(clip, "circle", { r: 48 });
  const g = svgEl(svg, "g", { "clip-path": "url(#att-clip)" });
  const horizon = svgEl(g, "g", {});
  svgEl(horizon, "rect", { x: -150, y: -150, width: 300, height: 150, fill: "#2f6fb0" });
  svgEl(horizon, "rect", { x: -150, y: 0, width: 300, height: 150, fill: "#7a5230" });
  svgEl(horizon, "line", { x1: -150, y1: 0, x2: 150, y2: 0, stroke: "#fff" });
  for (const p of [-20, -10, 10, 20]) svgEl(horizon, "line", { x1: -10, y1: -p * 1.5, x2: 10, y2: -p * 1.5, stroke: "#fff", "stroke-width": 0.6 });
  svgEl(svg, "path", { d: "M-25 0 H-8 L0 6 L8 0 H25", fill: "none", stroke: "#f5d90a", "stroke-width": 2.5 });
  svgEl(svg, "circle", { r: 48, fill: "none", stroke: "#2f4157", "stroke-width": 2 });
  return (roll, pitch) => horizon.setAttribute("transform", `rotate(${-roll}) translate(0 ${pitch * 1.5})`);
})();

const compass = (() => {
  const svg = document.getElementById("heading");
  svgEl(svg, "circle", { r: 48, fill: "#0d1219", stroke: "#2f4157" });
  const rose = svgEl(svg, "g", {});
  for (let d = 0; d < 360; d += 30) {
    const a = d * Math.PI / 180;
    svgEl(rose, "line", { x1: 40 * Math.sin(a), y1: -40 * Math.cos(a), x2: 46 * Math.sin(a), y2: -46 * Math.cos(a), stroke: "#8a97a6" });
    const t = svgEl(rose, "text", { x: 33 * Math.sin(a), y: -33 * Math.cos(a) + 3, fill: "#dde4ec", "font-size": 8, "text-anchor": "middle" });
    t.textContent = { 0: "N", 90: "E", 180: "S", 270: "W" }[d] || d / 10;
  }
  svgEl(svg, "path", { d: "M0 -20 L6 10 L0 5 L-6 10 Z", fill: "#f5d90a" });
  return (hdg) => rose.setAttribute("transform", `rotate(${-hdg})`);
})();

function renderInstruments(s) {
  attitude(s.roll_deg, s.pitch_deg);
  airspeedDial(s.airspeed_mps); altDial(s.alt_m); varioDial(s.climb_mps); turnDial(s.turn_rate_dps);
  compass(s.heading_deg);
}
function renderReadouts(s) {
  renderHeader(s);
  setText("roll-value", s.roll_deg.toFixed(1)); setText("pitch-value", s.pitch_deg.toFixed(1));
  setText("airspeed-value", s.airspeed_mps.toFixed(1)); setText("alt-value", s.alt_m.toFixed(1));
  setText("heading-value", s.heading_deg.toFixed(0)); setText("vs-value", s.climb_mps.toFixed(1));
  setText("turn-value", s.turn_rate_dps.toFixed(1));
}

// --- plots (uPlot) ----------------------------------------------------------------------------
// Built from the history the view sends on connecting (each plot's quantity and unit, one
// place: the view's PLOTS), filled with its last minute, then fed by each snapshot.
let SERIES = [], WINDOW_S = 60, plots = [], plotData = [[]];
const PLOT_HEIGHT = 150;
function startPlots(history) {
  if (!plots.length) {
    SERIES = history.plots; WINDOW_S = history.window_s;
    plots = SERIES.map(({ quantity, symbol, unit }, i) => new uPlot({
      title: quantity, width: 300, height: PLOT_HEIGHT, legend: { show: false }, cursor: { show: false },
      scales: { x: { time: false } },
      axes: [
        { label: "vehicle time [s]", labelSize: 16, labelFont: "11px sans-serif", stroke: "#8a97a6", grid: { stroke: "#223042" } },
        { label: `${symbol} [${unit}]`, labelSize: 16, labelFont: "11px sans-serif", stroke: "#8a97a6",
          grid: { stroke: "#223042" }, size: 48, space: 18 },
      ],
      series: [{ label: "vehicle time [s]" }, { label: quantity, stroke: `hsl(${i * 57}, 70%, 60%)`, width: 1.5 }],
    }, [[], []], document.getElementById("plots")));
    resizePlots();
  }
  plotData = [history.t_s.slice()].concat(SERIES.map(({ key }) => history.series[key].slice()));
}
function resizePlots() {
  const w = Math.max(240, document.getElementById("plots").clientWidth / (innerWidth > 800 ? 2 : 1) - 8);
  plots.forEach((p) => p.setSize({ width: w, height: PLOT_HEIGHT }));
}
addEventListener("resize", resizePlots);
function recordPlots(s) {
  if (!plots.length) return; // the history has not come yet
  const t = s.time_boot_ms / 1000;
  const last = plotData[0][plotData[0].length - 1];
  if (t === last) return;
  if (t < last) plotData.forEach((a) => (a.length = 0)); // a restart
  plotData[0].push(t);
  SERIES.forEach(({ key }, i) => plotData[i + 1].push(s[key]));
  while (plotData[0].length && plotData[0][0] < t - WINDOW_S) plotData.forEach((a) => a.shift());
}
function drawPlots() { plots.forEach((p, i) => p.setData([plotData[0], plotData[i + 1]])); }

// --- map (canvas, local north-east metres about home) -----------------------------------------
// Two frames over the same layers: the map (fitted to the path, zoom and pan by hand) and its
// inset, INSET_M across and centred on the aircraft, where a metre of error is 3-4 pixels.
const map = document.getElementById("map");
const insetCanvas = document.getElementById("map-inset");
const view = { canvas: map, cx: 0, cy: 0, scale: 0.25, fitted: false }; // centre (east, north) m; pixels per metre
const inset = { canvas: insetCanvas, cx: 0, cy: 0, scale: 1 };
const tiles = new Map();
function toPx(f, n, e) { return [f.canvas.width / 2 + (e - f.cx) * f.scale, f.canvas.height / 2 - (n - f.cy) * f.scale]; }
function toNe(f, x, y) { return [f.cy - (y - f.canvas.height / 2) / f.scale, f.cx + (x - f.canvas.width / 2) / f.scale]; }
function polyline(ctx, f, pts, color, width, closed, dash) {
  if (!pts || pts.length < 2) return;
  ctx.beginPath();
  pts.forEach(([n, e], i) => { const [x, y] = toPx(f, n, e); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
  if (closed) ctx.closePath();
  ctx.setLineDash(dash || []);
  ctx.strokeStyle = color; ctx.lineWidth = width; ctx.stroke();
  ctx.setLineDash([]);
}
function dot(ctx, f, ne, color, r) {
  if (!ne) return;
  const [x, y] = toPx(f, ne[0], ne[1]);
  ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fillStyle = color; ctx.fill();
}
function drawTiles(ctx, f) {
  // Web-Mercator tiles under the local frame, only when a tile URL is configured and the
  // vehicle's home is known; a tile that does not load is simply not drawn (offline).
  if (!TILE_URL || !layers.home_lla) return;
  const [lat0, lon0] = layers.home_lla;
  const mPerDegLat = 111320, mPerDegLon = 111320 * Math.cos(lat0 * Math.PI / 180);
  const z = Math.max(1, Math.min(19, Math.round(Math.log2(f.scale * 156543 * Math.cos(lat0 * Math.PI / 180)))));
  const n = 2 ** z;
  const tileOf = (lat, lon) => [(lon + 180) / 360 * n, (1 - Math.log(Math.tan(lat * Math.PI / 180) + 1 / Math.cos(lat * Math.PI / 180)) / Math.PI) / 2 * n];
  const latOf = (ty) => Math.atan(Math.sinh(Math.PI * (1 - 2 * ty / n))) * 180 / Math.PI;
  const [nw, ne] = [toNe(f, 0, 0), toNe(f, f.canvas.width, f.canvas.height)];
  const [x0, y0] = tileOf(lat0 + nw[0] / mPerDegLat, lon0 + nw[1] / mPerDegLon);
  const [x1, y1] = tileOf(lat0 + ne[0] / mPerDegLat, lon0 + ne[1] / mPerDegLon);
  for (let tx = Math.floor(x0); tx <= Math.floor(x1) && tx - x0 < 16; tx++) {
    for (let ty = Math.floor(y0); ty <= Math.floor(y1) && ty - y0 < 16; ty++) {
      const key = `${z}/${tx}/${ty}`;
      let img = tiles.get(key);
      if (!img) { img = new Image(); img.onload = drawMap; img.src = TILE_URL.replace("{z}", z).replace("{x}", tx).replace("{y}", ty); tiles.set(key, img); }
      if (!img.complete || !img.naturalWidth) continue;
      const lonA = tx / n * 360 - 180, lonB = (tx + 1) / n * 360 - 180;
      const [xa, ya] = toPx(f, (latOf(ty) - lat0) * mPerDegLat, (lonA - lon0) * mPerDegLon);
      const [xb, yb] = toPx(f, (latOf(ty + 1) - lat0) * mPerDegLat, (lonB - lon0) * mPerDegLon);
      ctx.drawImage(img, xa, ya, xb - xa, yb - ya);
    }
  }
}
function fitView() {
  const pts = layers.auto_path.concat(layers.path, layers.mission, layers.fence, [[0, 0]]);
  if (pts.length < 2) return;
  const ns = pts.map((p) => p[0]), es = pts.map((p) => p[1]);
  const [n0, n1, e0, e1] = [Math.min(...ns), Math.max(...ns), Math.min(...es), Math.max(...es)];
  view.cy = (n0 + n1) / 2; view.cx = (e0 + e1) / 2;
  view.scale = 0.9 * Math.min(map.width / Math.max(e1 - e0, 50), map.height / Math.max(n1 - n0, 50));
  view.fitted = true;
}
function fitCanvas(canvas) {
  const rect = canvas.getBoundingClientRect();
  if (canvas.width !== Math.round(rect.width) || canvas.height !== Math.round(rect.height)) {
    canvas.width = Math.round(rect.width); canvas.height = Math.round(rect.height);
  }
}
function drawGrid(ctx, f, step) {
  ctx.strokeStyle = "#1c2633"; ctx.lineWidth = 1;
  const [nTop, eLeft] = toNe(f, 0, 0), [nBot, eRight] = toNe(f, f.canvas.width, f.canvas.height);
  for (let e = Math.ceil(eLeft / step) * step; e < eRight; e += step) { const [x] = toPx(f, 0, e); ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, f.canvas.height); ctx.stroke(); }
  for (let n = Math.ceil(nBot / step) * step; n < nTop; n += step) { const [, y] = toPx(f, n, 0); ctx.beginPath(); ctx.moveTo(0, y); ctx.lineTo(f.canvas.width, y); ctx.stroke(); }
}
// What a map shows, in either frame: the mission's path (the last followed in AUTO) stays
// drawn in white whatever the mode; the path followed now, where it is another (an RTL's
// loiter about home), is drawn dashed in cyan.
function drawLayers(ctx, f) {
  polyline(ctx, f, layers.fence, "#e5484d", 1.5, true);
  const autoPath = layers.auto_path.length ? layers.auto_path : layers.path;
  polyline(ctx, f, autoPath, "#dde4ec", 1.2, false);
  if (layers.auto_path.length && state && state.mode !== "AUTO") polyline(ctx, f, layers.path, "#3ad6e0", 1.2, false, [6, 4]);
  polyline(ctx, f, layers.mission, "#f5d90a", 1, false);
  (layers.mission || []).forEach((p) => dot(ctx, f, p, "#f5d90a", 3));
  polyline(ctx, f, state ? layers.track.concat([[state.north_m, state.east_m]]) : layers.track, "#4fb3ff", 1.5, false);
  dot(ctx, f, [0, 0], "#46a758", 5); // home
  if (layers.guided) dot(ctx, f, layers.guided, "#ff8b3e", 5);
  if (state) {
    dot(ctx, f, state.particle_ne, "#ff4fd8", 4);
    const [x, y] = toPx(f, state.north_m, state.east_m);
    const a = state.yaw_deg * Math.PI / 180;
    ctx.save(); ctx.translate(x, y); ctx.rotate(a);
    ctx.beginPath(); ctx.moveTo(0, -9); ctx.lineTo(6, 7); ctx.lineTo(0, 3); ctx.lineTo(-6, 7); ctx.closePath();
    ctx.fillStyle = "#fff"; ctx.fill(); ctx.restore();
  }
}
function drawMap() {
  fitCanvas(map);
  if (!view.fitted && (layers.path.length || layers.auto_path.length)) fitView();
  const ctx = map.getContext("2d");
  ctx.clearRect(0, 0, map.width, map.height);
  drawTiles(ctx, view);
  const step = 100 * Math.max(1, 2 ** Math.round(Math.log2(0.5 / view.scale)));
  drawGrid(ctx, view, step);
  drawLayers(ctx, view);
  ctx.fillStyle = "#8a97a6"; ctx.font = "11px sans-serif";
  ctx.fillText(`grid ${step} m · white: mission · cyan: followed now · blue: track · magenta: particle · green: home`, 6, map.height - 6);
  drawInset();
}
function drawInset() {
  fitCanvas(insetCanvas);
  inset.scale = insetCanvas.width / INSET_M;
  if (state) { inset.cx = state.east_m; inset.cy = state.north_m; }
  const ctx = insetCanvas.getContext("2d");
  ctx.fillStyle = "#0d1219"; ctx.fillRect(0, 0, insetCanvas.width, insetCanvas.height);
  drawGrid(ctx, inset, 10);
  drawLayers(ctx, inset);
  ctx.fillStyle = "#dde4ec"; ctx.font = "10px sans-serif";
  ctx.fillText(`${INSET_M} m · grid 10 m`, 5, 13);
  if (state) ctx.fillText(`cross-track ${state.xtrack_m.toFixed(1)} m`, 5, insetCanvas.height - 6);
}
let drag = null;
map.addEventListener("mousedown", (ev) => { drag = { x: ev.offsetX, y: ev.offsetY, cx: view.cx, cy: view.cy, moved: false }; });
map.addEventListener("mousemove", (ev) => {
  if (!drag) return;
  const dx = ev.offsetX - drag.x, dy = ev.offsetY - drag.y;
  if (Math.abs(dx) + Math.abs(dy) > 4) drag.moved = true;
  view.cx = drag.cx - dx / view.scale; view.cy = drag.cy + dy / view.scale; drawMap();
});
map.addEventListener("mouseup", (ev) => {
  if (drag && !drag.moved) {
    const [n, e] = toNe(view, ev.offsetX, ev.offsetY);
    send({ op: "goto", north_m: Math.round(n), east_m: Math.round(e) });
  }
  drag = null;
});
map.addEventListener("wheel", (ev) => { ev.preventDefault(); view.scale *= ev.deltaY < 0 ? 1.2 : 1 / 1.2; drawMap(); }, { passive: false });

// --- gains ------------------------------------------------------------------------------------
function renderGains(s) {
  const box = document.getElementById("gains");
  setText("gains-law", s.law);
  for (const [name, value] of Object.entries(s.gains)) {
    let row = document.getElementById("gain-row-" + name);
    if (!row) {
      row = document.createElement("div"); row.className = "row"; row.id = "gain-row-" + name;
      row.innerHTML = `<label for="gain-${name}">${name}</label><input id="gain-${name}" type="number" step="any">` +
        `<span id="gain-${name}-unit" class="unit"></span><button id="gain-${name}-set">set</button>` +
        `<span id="gain-${name}-spec" class="spec"></span><span id="gain-${name}-status" class="status"></span>`;
      box.appendChild(row);
      const spec = gainSpecs[name]; // this install's parameter specs: PARAM_VALUE carries no unit or range
      if (spec) {
        const input = row.querySelector("input");
        input.min = spec.min; input.max = spec.max; input.title = spec.description;
        row.querySelector(".unit").textContent = spec.unit || "–";
        row.querySelector(".spec").textContent = `${spec.description}; range ${spec.min} … ${spec.max}` +
          (spec.unit ? ` ${spec.unit}` : "") + `, default ${spec.default}`;
      }
      const input = row.querySelector("input");
      input.addEventListener("input", () => { input.dataset.dirty = "1"; }); // the user's edit is kept
      const submit = () => { send({ op: "param", name, value: Number(input.value) }); input.dataset.sent = "1"; };
      row.querySelector("button").onclick = submit;
      input.addEventListener("keydown", (ev) => { if (ev.key === "Enter") submit(); });
    }
    const input = document.getElementById("gain-" + name);
    const change = s.changes[name], status = document.getElementById(`gain-${name}-status`);
    if (input.dataset.sent && change && change.state !== "pending") { delete input.dataset.sent; delete input.dataset.dirty; }
    if (document.activeElement !== input && !input.dataset.dirty) input.value = value;
    if (change) {
      status.className = "status " + change.state;
      // the vehicle's reason once, as it came; one that filled its STATUSTEXT (50 characters,
      // and the daemon sends no continuation) says it may go on
      const cut = change.cut ? " (50 characters, a STATUSTEXT's most: the vehicle's reason may go on)" : "";
      const text = change.state === "accepted" ? `accepted ${change.value}` :
        change.state === "refused" ? `refused: ${change.reason}${cut}` : `sent ${change.asked}…`;
      setText(`gain-${name}-status`, text);
    }
  }
}

// --- console ----------------------------------------------------------------------------------
function addConsole(line) {
  const ol = document.getElementById("console");
  const li = document.createElement("li");
  li.className = "sev" + line.severity; li.textContent = line.text;
  ol.appendChild(li);
  while (ol.children.length > 300) ol.removeChild(ol.firstChild);
  ol.scrollTop = ol.scrollHeight;
}
function renderConsole(s) {
  for (const line of s.console) if (line.id > consoleSeen) { addConsole(line); consoleSeen = line.id; }
}

// --- 3-D (three.js, WebGL) --------------------------------------------------------------------
const three = (() => {
  const box = document.getElementById("three");
  const probe = document.createElement("canvas");
  if (!(probe.getContext("webgl2") || probe.getContext("webgl"))) {
    box.textContent = "the 3-D view needs WebGL, which this browser does not offer";
    return null;
  }
  const renderer = new THREE.WebGLRenderer({ antialias: true });
  box.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x0d1219);
  const camera = new THREE.PerspectiveCamera(55, 1, 1, 20000);
  scene.add(new THREE.AmbientLight(0xffffff, 0.6));
  const sun = new THREE.DirectionalLight(0xffffff, 0.9); sun.position.set(300, 800, 200); scene.add(sun);
  scene.add(new THREE.GridHelper(4000, 40, 0x2f4157, 0x1c2633));
  // the aircraft: fuselage, wing, tail (x forward, y up, z right in its own frame)
  const plane = new THREE.Group();
  const mat = new THREE.MeshLambertMaterial({ color: 0xdde4ec });
  const fus = new THREE.Mesh(new THREE.BoxGeometry(10, 1.2, 1.2), mat); plane.add(fus);
  const wing = new THREE.Mesh(new THREE.BoxGeometry(2.5, 0.3, 16), new THREE.MeshLambertMaterial({ color: 0x4fb3ff })); wing.position.x = 1; plane.add(wing);
  const tail = new THREE.Mesh(new THREE.BoxGeometry(1.5, 0.2, 5), mat); tail.position.x = -4.5; plane.add(tail);
  const fin = new THREE.Mesh(new THREE.BoxGeometry(1.5, 2.5, 0.2), mat); fin.position.set(-4.5, 1.2, 0); plane.add(fin);
  plane.scale.setScalar(1.5);
  scene.add(plane);
  const lineOf = (color) => { const l = new THREE.Line(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ color })); scene.add(l); return l; };
  const pathLine = lineOf(0xdde4ec), trackLine = lineOf(0x4fb3ff);
  // world: x = east, y = up, z = -north (three.js is right-handed, y up)
  const world = (n, e, up) => new THREE.Vector3(e, up, -n);
  const setLine = (line, pts, up) => line.geometry.setFromPoints(pts.map(([n, e]) => world(n, e, up)));
  return {
    layers(l, alt) { setLine(pathLine, l.auto_path.length ? l.auto_path : l.path, alt); setLine(trackLine, l.track.slice(-600), alt); },
    render(s) {
      const w = box.clientWidth, h = box.clientHeight;
      if (renderer.domElement.width !== w || renderer.domElement.height !== h) { renderer.setSize(w, h); camera.aspect = w / h; camera.updateProjectionMatrix(); }
      const pos = world(s.north_m, s.east_m, s.alt_m);
      plane.position.copy(pos);
      const d = Math.PI / 180;
      plane.rotation.set(0, 0, 0);
      plane.rotation.order = "YZX";
      plane.rotation.y = -(s.yaw_deg * d) + Math.PI / 2; // heading from north, clockwise
      plane.rotation.z = s.pitch_deg * d;
      plane.rotation.x = s.roll_deg * d;
      const back = new THREE.Vector3(-Math.sin(s.yaw_deg * d), 0, Math.cos(s.yaw_deg * d)).multiplyScalar(120);
      camera.position.copy(pos).add(back).add(new THREE.Vector3(0, 45, 0));
      camera.lookAt(pos);
      renderer.render(scene, camera);
    },
  };
})();

// --- one snapshot ---------------------------------------------------------------------------
// Drawing runs once per animation frame with the newest snapshot: a slow frame (software
// WebGL, a phone) skips snapshots instead of queueing them, so the page never falls behind.
let drawPending = false;
function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => { drawPending = false; draw(); });
}
function draw() {
  const s = state;
  if (!s) return; // the history came first: the first snapshot draws
  renderInstruments(s); drawPlots(); renderGains(s); renderConsole(s);
  drawMap();
  if (three) { three.layers(layers, s.alt_m); three.render(s); }
}

resizePlots();
drawMap();
connect();
