// The explorer page: everything it shows comes from the server's JSON API (/api/model,
// /api/front, /api/state through the /api/live WebSocket) and everything it changes goes
// through it (POST /api/preference, POST /api/target).  Plain JavaScript and plotly.js.
"use strict";

const $ = (id) => document.getElementById(id);
// The attribute, not the property: an <svg> has no ``hidden`` property, only HTML elements do.
const show = (id, shown = true) => $(id).toggleAttribute("hidden", !shown);
const SEND_EVERY_MS = 150;   // while dragging, at most this often a preference is published

let model = null;      // GET /api/model
let front = null;      // GET /api/front
let state = null;      // the newest state from the live channel
let dragging = false;  // the user is moving the picker: do not move it under them
let touched = 0;       // when the user last moved it (the controller's answers lag behind)
const SETTLE_MS = 1000;
let target = null;     // the last target answer
let shownEpisodes = "", shownPredicted = "";

const formatPreference = (w) => "(" + w.map((x) => x.toFixed(3)).join(", ") + ")";
const formatNumber = (x) => (x === null || x === undefined ? "–" : x.toFixed(1));

async function api(path, body) {
  const options = body === undefined ? {} : {
    method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body)};
  const response = await fetch(path, options);
  const data = await response.json();
  if (!response.ok) throw new Error(data.error || response.statusText);
  return data;
}

// -- preference: publish, throttled while dragging ---------------------------------------------

// One request in flight at a time, so they reach the server in order; while one is out, the
// newest preference waits (older ones are dropped), sent SEND_EVERY_MS after the last.
let pending = null, inFlight = false;

function requestPreference(preference) {
  touched = performance.now();
  pending = preference;
  if (!inFlight) sendPending();
}

// The requested preference, and whether the controller has confirmed it (the explorer sends
// it again until it does; until then the page says why it is not applied yet).
function showRequested(requested, delivery) {
  const waiting = delivery && delivery.state === "pending";
  $("requested").textContent = formatPreference(requested) +
    (waiting ? ` (not applied yet: ${delivery.why}; ${delivery.waited_s} s)` : "");
  $("requested").className = waiting ? "warn" : "";
}

function sendPending() {
  const preference = pending;
  pending = null;
  inFlight = true;
  api("/api/preference", {preference})
    .then((answer) => { showRequested(answer.requested, answer.delivery); })
    .catch((error) => { $("requested").textContent = error.message; })
    .finally(() => setTimeout(() => {
      inFlight = false;
      if (pending) sendPending();
    }, SEND_EVERY_MS));
}

// -- pickers ------------------------------------------------------------------------------------

function buildSliderPicker() {
  const [left, right] = model.objective_names;
  $("slider-left").textContent = left;
  $("slider-right").textContent = right;
  show("slider-picker");
  const slider = $("slider");
  slider.addEventListener("pointerdown", () => { dragging = true; });
  for (const end of ["pointerup", "pointercancel", "lostpointercapture"]) {
    slider.addEventListener(end, () => { dragging = false; });
  }
  slider.addEventListener("input", () => {
    const s = Number(slider.value);
    requestPreference([1 - s, s]);
  });
  slider.addEventListener("change", () => { dragging = false; });
}

// The triangle's corners are the one-objective preferences; a point is their weighted mean.
const CORNERS = [[120, 20], [15, 195], [225, 195]];

function trianglePoint(w) {
  return [0, 1].map((axis) => w.reduce((sum, wi, i) => sum + wi * CORNERS[i][axis], 0));
}

function triangleWeights(x, y) {
  const [[x0, y0], [x1, y1], [x2, y2]] = CORNERS;
  const det = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2);
  let a = ((y1 - y2) * (x - x2) + (x2 - x1) * (y - y2)) / det;
  let b = ((y2 - y0) * (x - x2) + (x0 - x2) * (y - y2)) / det;
  let w = [a, b, 1 - a - b].map((v) => Math.max(0, v));   // outside: the nearest edge
  const sum = w.reduce((s, v) => s + v, 0);
  return w.map((v) => v / sum);
}

function buildTrianglePicker() {
  const svg = $("triangle");
  model.objective_names.forEach((name, i) => { $(`corner-${i}`).textContent = name; });
  show("triangle");
  const place = (event) => {
    const box = svg.getBoundingClientRect();
    const x = (event.clientX - box.left) * 240 / box.width;
    const y = (event.clientY - box.top) * 215 / box.height;
    const w = triangleWeights(x, y);
    moveHandle(w);
    requestPreference(w);
  };
  svg.addEventListener("pointerdown", (event) => {
    dragging = true;
    svg.setPointerCapture(event.pointerId);
    place(event);
  });
  svg.addEventListener("pointermove", (event) => { if (dragging) place(event); });
  for (const end of ["pointerup", "pointercancel", "lostpointercapture"]) {
    svg.addEventListener(end, () => { dragging = false; });
  }
}

function moveHandle(w) {
  const [x, y] = trianglePoint(w);
  $("handle").setAttribute("cx", x);
  $("handle").setAttribute("cy", y);
}

function showActiveOnPicker(active) {
  if (model.obj_dim === 3) {
    const [x, y] = trianglePoint(active);
    $("active-dot").setAttribute("cx", x);
    $("active-dot").setAttribute("cy", y);
  }
  // The picker follows a preference set elsewhere, not the answers to the user's own drag.
  if (!dragging && performance.now() - touched > SETTLE_MS) moveHandleTo(active);
}

// -- the front ----------------------------------------------------------------------------------

function axes() {
  if (model.obj_dim === 2) return [0, 1];
  return [Number($("axis-x").value), Number($("axis-y").value)];
}

async function loadFront() {
  let loaded;
  try {
    loaded = await api("/api/front");
  } catch (error) {
    if (!front) $("front").textContent = error.message;   // nothing drawn yet: say why
    setTimeout(loadFront, 3000);
    return;
  }
  // Redraw only for a new grid (the dense one replacing the evaluation): a redraw resets zoom.
  if (!front || loaded.grid !== front.grid) {
    front = loaded;
    drawFront();
  }
  if (front.grid !== "dense") setTimeout(loadFront, 10000);  // the dense grid comes later
}

function drawFront() {
  const [ix, iy] = axes();
  const names = model.objective_names;
  const column = (rows, i) => rows.map((row) => row[i]);
  const frontTrace = {
    name: `learned front (${front.objectives.length} preferences)`, mode: "markers",
    type: "scatter", x: column(front.objectives, ix), y: column(front.objectives, iy),
    text: front.preferences.map(formatPreference), hoverinfo: "x+y+text",
    marker: {size: 4, color: "#9aa7b8"}};
  if (model.obj_dim === 3) {
    const third = 3 - ix - iy;
    Object.assign(frontTrace.marker, {color: column(front.objectives, third),
                                      colorscale: "Viridis", showscale: true,
                                      colorbar: {title: {text: names[third]}}});
  }
  const traces = [
    frontTrace,
    {name: "finished episodes", mode: "markers", type: "scatter", x: [], y: [], text: [],
     marker: {size: 9, color: "#1f77b4", line: {color: "#fff", width: 1}}},
    {name: "predicted at the active preference", mode: "markers", type: "scatter",
     x: [], y: [], marker: {size: 16, symbol: "star", color: "#d62728"}},
  ];
  const layout = {margin: {t: 10, r: 10}, legend: {orientation: "h", y: -0.15},
                  xaxis: {title: {text: names[ix]}}, yaxis: {title: {text: names[iy]}}};
  $("front").textContent = "";
  Plotly.newPlot("front", traces, layout, {displaylogo: false, responsive: true});
  shownEpisodes = "";
  shownPredicted = "";
  if (state) updateFront(state);
}

function updateFront(s) {
  if (!front) return;
  const [ix, iy] = axes();
  const names = model.objective_names;
  // The server keeps the last 100 episodes: the newest one's end time tells a new list.
  const newest = s.episodes.length ? s.episodes[s.episodes.length - 1].end_sim_time : null;
  const episodesKey = `${s.episodes.length}:${newest}`;
  if (episodesKey !== shownEpisodes) {
    shownEpisodes = episodesKey;
    const points = s.episodes.map((e) => names.map((n) => e.objectives[n]));
    // Hollow: the preference changed during the episode, so it belongs to no one preference;
    // a cross: the robot fell.
    Plotly.restyle("front", {
      x: [points.map((p) => p[ix])], y: [points.map((p) => p[iy])],
      text: [s.episodes.map((e) => (e.preference ? formatPreference(e.preference) : "") +
                                   (e.mixed ? " (changed during the episode)" : "") +
                                   (e.fell ? ` (fell after ${e.steps} steps)` : ""))],
      "marker.symbol": [s.episodes.map((e) => (e.fell ? "x" :
                                               e.mixed ? "circle-open" : "circle"))]}, [1]);
  }
  const predicted = s.predicted ? names.map((n) => s.predicted[n]) : null;
  const key = JSON.stringify(predicted);
  if (key !== shownPredicted) {
    shownPredicted = key;
    Plotly.restyle("front", {x: [predicted ? [predicted[ix]] : []],
                             y: [predicted ? [predicted[iy]] : []]}, [2]);
  }
}

function buildAxisChoice() {
  if (model.obj_dim !== 3) return;
  for (const id of ["axis-x", "axis-y"]) {
    model.objective_names.forEach((name, i) => $(id).add(new Option(name, i)));
    $(id).addEventListener("change", () => { if (front) drawFront(); });
  }
  $("axis-x").value = 0;
  $("axis-y").value = 1;
  show("axes");
}

// -- live state and frames ------------------------------------------------------------------------

function buildLiveTable() {
  const body = document.querySelector("#live tbody");
  model.objective_names.forEach((name, i) => {
    body.insertAdjacentHTML("beforeend", `<tr><th></th><td id="running-${i}">–</td>` +
                            `<td id="last-${i}">–</td><td id="predicted-${i}">–</td></tr>`);
    body.lastElementChild.firstElementChild.textContent = name;
  });
}

function updateState(s) {
  state = s;
  const names = model.objective_names;
  names.forEach((name, i) => {
    $(`running-${i}`).textContent = formatNumber(s.running.objectives[name]);
    $(`last-${i}`).textContent = s.last_episode ? formatNumber(s.last_episode.objectives[name])
                                                : "–";
    $(`predicted-${i}`).textContent = s.predicted ? formatNumber(s.predicted[name]) : "–";
  });
  const fallen = s.episodes.filter((e) => e.fell).length;
  $("sim-time").textContent = s.sim_time === null ? "no sim time yet" :
    `sim time ${s.sim_time.toFixed(2)} s; running episode: ${s.running.steps} steps` +
    `${s.running.mixed ? " (the preference changed during it)" : ""}; ` +
    `${s.episodes.length} finished${fallen ? `, ${fallen} fell` : ""}`;
  if (s.preference) {
    $("active").textContent = formatPreference(s.preference);
    showActiveOnPicker(s.preference);
  }
  if (s.requested && !pending) showRequested(s.requested, s.delivery);
  const view = s.robot_view;
  $("render-status").textContent = view.frames ? `${view.fps.toFixed(1)} frames/s, ` +
    `${view.frames} drawn (${view.note})` : view.note;
  $("render-status").className = view.frames ? "" : "warn";
  const nodes = Object.entries(s.nodes).map(([name, node]) =>
    `${name}: ${node.running ? (node.level || "running") : "not heard from"}` +
    (node.message && node.level !== "OK" ? ` (${node.message})` : ""));
  if (s.joint_states) nodes.push(s.joint_states);
  $("node-status").textContent = nodes.join("; ");
  const healthy = Object.values(s.nodes).every((node) => node.running) && !s.joint_states;
  $("node-status").className = healthy ? "ok" : "warn";
  updateFront(s);
}

let shownUrl = null, loadingUrl = null;

function showFrame(blob) {
  // A frame that arrives while the previous one still decodes replaces it: revoke that one.
  if (loadingUrl) URL.revokeObjectURL(loadingUrl);
  const url = loadingUrl = URL.createObjectURL(blob);
  const image = $("robot");
  image.onload = image.onerror = () => {
    if (shownUrl) URL.revokeObjectURL(shownUrl);
    shownUrl = url;
    loadingUrl = null;
  };
  image.src = url;
  image.dataset.frames = Number(image.dataset.frames) + 1;
}

function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/api/live`);
  socket.binaryType = "blob";
  socket.onopen = () => { $("connection").textContent = "live"; $("connection").className = "ok"; };
  socket.onmessage = (event) => {
    if (typeof event.data === "string") updateState(JSON.parse(event.data));
    else showFrame(event.data);
  };
  socket.onclose = () => {
    $("connection").textContent = "disconnected; reconnecting…";
    $("connection").className = "error";
    setTimeout(connect, 1000);
  };
}

// -- target queries ---------------------------------------------------------------------------------

function buildTargetForm() {
  const body = document.querySelector("#target-bounds tbody");
  model.objective_names.forEach((name, i) => {
    body.insertAdjacentHTML("beforeend", `<tr><th></th>` +
      `<td><input type="number" id="min-${i}" step="any"></td>` +
      `<td><input type="number" id="max-${i}" step="any"></td></tr>`);
    body.lastElementChild.firstElementChild.textContent = name;
  });
  $("maximize").add(new Option("(nothing)", ""));
  model.objective_names.forEach((name) => $("maximize").add(new Option(name, name)));
  $("maximize").value = model.objective_names[model.obj_dim - 1];
  $("target-form").addEventListener("submit", (event) => { event.preventDefault(); findTarget(); });
  $("apply").addEventListener("click", () => {
    if (target) { moveHandleTo(target.preference); requestPreference(target.preference); }
  });
}

function moveHandleTo(preference) {
  if (model.obj_dim === 2) $("slider").value = preference[1];
  else moveHandle(preference);
}

async function findTarget() {
  const constraints = [];
  model.objective_names.forEach((name, i) => {
    const bound = {objective: name};
    for (const key of ["min", "max"]) {
      const text = $(`${key}-${i}`).value;
      if (text !== "") bound[key] = Number(text);
    }
    if (Object.keys(bound).length > 1) constraints.push(bound);
  });
  const maximize = $("maximize").value || null;
  try {
    target = await api("/api/target", {constraints, maximize});
  } catch (error) {
    target = null;
    $("target-result").textContent = error.message;
    $("target-result").className = "error";
    show("apply", false);
    return;
  }
  const predicted = model.objective_names.map(
    (name) => `${name} ${formatNumber(target.predicted[name])}`).join(", ");
  $("target-result").textContent = (target.feasible ? "feasible: " : "infeasible; closest: ") +
    `preference ${formatPreference(target.preference)} → ${predicted}`;
  $("target-result").className = target.feasible ? "ok" : "warn";
  show("apply");
}

// -- start --------------------------------------------------------------------------------------------

async function start() {
  model = await api("/api/model");
  $("model-name").textContent = `${model.env_id}: ${model.objective_names.join(" vs ")}` +
    (model.real_time ? " (real time)" : " (lockstep)");
  if (model.obj_dim === 2) buildSliderPicker(); else buildTrianglePicker();
  buildAxisChoice();
  buildLiveTable();
  buildTargetForm();
  connect();
  loadFront();
}

start().catch((error) => { $("model-name").textContent = error.message; });
