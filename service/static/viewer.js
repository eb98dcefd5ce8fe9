// reachplan viewer: plans through the API, then draws the robot, the obstacles, the goal point
// and the motion (canvas 2-D, painter's algorithm; no library), with plots of the joint table.
"use strict";

const $ = (id) => document.getElementById(id);
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                "#7f7f7f"];
const MAX_FRAMES = 240;
const state = { robots: {}, scenes: [], plan: null, kin: null, frames: [], nWay: 0,
                frame: 0, playing: false, az: -0.9, el: 0.45, dist: 2.4, target: [0.3, 0, 0.4] };

// Where the service has API keys, the page asks for one on the first 401 and keeps it for the
// tab's life (sessionStorage), sending it as a bearer token with every call.
async function api(method, path, body, asked = false) {
  const headers = { "Content-Type": "application/json" };
  const key = sessionStorage.getItem("reachplan-api-key");
  if (key) headers.Authorization = "Bearer " + key;
  const response = await fetch(path, { method, headers,
                                      body: body === undefined ? undefined : JSON.stringify(body) });
  if (response.status === 401 && !asked) {
    const given = window.prompt("This reachplan service needs an API key:");
    if (given) {
      sessionStorage.setItem("reachplan-api-key", given.trim());
      return api(method, path, body, true);
    }
  }
  const data = await response.json();
  if (!response.ok) {
    const e = data.error || {};
    throw new Error(`${response.status} ${e.code}${e.field ? " (" + e.field + ")" : ""}: ${e.message}`);
  }
  return data;
}

function setStatus(text) { $("status").textContent = text; }

function defaultRequest(robot) {
  return { robot, goal: { position: [0.4, 0.2, 0.5], tolerance_m: 0.01 }, obstacles: [] };
}

async function init() {
  const list = await api("GET", "/v1/robots");
  for (const r of list.robots) {
    state.robots[r.name] = r;
    $("robot").add(new Option(r.name, r.name));
  }
  state.scenes = await (await fetch("/viewer/scenes.json")).json();
  state.scenes.forEach((s, i) => $("scene").add(new Option(s.name, String(i))));
  $("scene").value = "0";
  chooseScene();
  $("scene").onchange = chooseScene;
  $("robot").onchange = () => { $("scene").value = ""; chooseScene(); };
  $("plan").onclick = () => plan().catch((e) => setStatus("error " + e.message));
  $("play").onclick = togglePlay;
  $("slider").oninput = () => { state.frame = +$("slider").value; state.playing = false; draw(); };
  installOrbit($("view"));
  setStatus("ready: pick a scene or edit the request, then Plan");
}

function chooseScene() {
  const i = $("scene").value;
  const request = i === "" ? defaultRequest($("robot").value) : state.scenes[+i].request;
  if (i !== "") $("robot").value = request.robot;
  $("request").value = JSON.stringify(request, null, 1);
}

async function plan() {
  const request = JSON.parse($("request").value);
  setStatus("planning...");
  const t0 = performance.now();
  // With a control law, ask for the simulated motion too: its tracking error is plotted.
  const sent = request.control && !(request.include || []).includes("simulated")
    ? { ...request, include: [...(request.include || []), "simulated"] } : request;
  const answer = await api("POST", "/v1/plans", sent);
  const rows = answer.table.q.length;
  const step = Math.max(1, Math.ceil(rows / MAX_FRAMES));
  state.frames = [];
  for (let i = 0; i < rows; i += step) state.frames.push(i);
  if (state.frames[state.frames.length - 1] !== rows - 1) state.frames.push(rows - 1);
  const configurations = state.frames.map((i) => answer.table.q[i]).concat(answer.waypoints);
  state.nWay = answer.waypoints.length;
  state.kin = await api("POST", "/v1/kinematics", { robot: answer.robot,
    obstacles: request.obstacles || [], configurations, geometry: true });
  state.plan = answer;
  state.request = request;
  state.frame = 0;
  const ee = state.kin.ee;
  state.target = [0, 1, 2].map((k) => ee.reduce((s, p) => s + p[k], 0) / ee.length * 0.6);
  $("slider").max = String(state.frames.length - 1);
  $("slider").value = "0";
  const m = answer.metrics;
  $("metrics").textContent = `${m.transitions} transitions, ${m.expanded} expanded, L/P ` +
    `${m.goal_directedness.toFixed(2)}, duration ${m.duration_s.toFixed(2)} s, energy ` +
    `${m.energy_j.toFixed(1)} J, end-effector error ${(1000 * m.end_effector_error_m).toFixed(1)} mm` +
    (m.end_effector_angle_error_rad === null ? "" :
      ` and ${m.end_effector_angle_error_rad.toFixed(4)} rad`) +
    `, collision-free: ${answer.verification.collision_free}`;
  setStatus(`planned in ${((performance.now() - t0) / 1000).toFixed(2)} s: ${rows} rows`);
  state.playing = true;
  $("play").textContent = "Pause";
  requestAnimationFrame(animate);
}

function togglePlay() {
  if (!state.plan) return;
  state.playing = !state.playing;
  if (state.playing && state.frame >= state.frames.length - 1) state.frame = 0;
  $("play").textContent = state.playing ? "Pause" : "Play";
  if (state.playing) requestAnimationFrame(animate);
}

let lastTick = null;
function animate(now) {
  if (!state.playing) { lastTick = null; return; }
  const t = state.plan.table.t;
  if (lastTick !== null) {
    const tNow = t[state.frames[state.frame]] + (now - lastTick) / 1000;
    while (state.frame < state.frames.length - 1 && t[state.frames[state.frame + 1]] <= tNow) {
      state.frame += 1;
    }
  }
  lastTick = now;
  $("slider").value = String(state.frame);
  draw();
  if (state.frame >= state.frames.length - 1) {
    state.playing = false;
    $("play").textContent = "Play";
    lastTick = null;
    return;
  }
  requestAnimationFrame(animate);
}

// ---- 3-D -------------------------------------------------------------------------------------
function rotation(qx, qy, qz, qw) {
  return [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
          [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
          [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]];
}

function camera(canvas) {
  const { az, el, dist, target } = state;
  const eye = [target[0] + dist * Math.cos(el) * Math.cos(az),
               target[1] + dist * Math.cos(el) * Math.sin(az), target[2] + dist * Math.sin(el)];
  const f = norm(sub(target, eye));
  const r = norm(cross(f, [0, 0, 1]));
  const u = cross(r, f);
  const focal = 1.1 * canvas.height;
  return (p) => {
    const d = sub(p, eye);
    const z = dot(d, f);
    return [canvas.width / 2 + focal * dot(d, r) / z, canvas.height / 2 - focal * dot(d, u) / z, z];
  };
}
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => { const n = Math.hypot(...a) || 1; return [a[0] / n, a[1] / n, a[2] / n]; };

function shade(hex, k) {
  const c = parseInt(hex.slice(1), 16);
  const ch = (s) => Math.round(((c >> s) & 255) * k);
  return `rgb(${ch(16)},${ch(8)},${ch(0)})`;
}

function draw() {
  const canvas = $("view");
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#ffffff";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const project = camera(canvas);
  const light = norm([0.4, -0.3, 0.85]);
  const tris = [];
  const addMesh = (vertices, triangles, color) => {
    const P = vertices.map(project);
    for (const [a, b, c] of triangles) {
      const n = norm(cross(sub(vertices[b], vertices[a]), sub(vertices[c], vertices[a])));
      const k = 0.35 + 0.65 * Math.abs(dot(n, light));
      tris.push([(P[a][2] + P[b][2] + P[c][2]) / 3, P[a], P[b], P[c], shade(color, k)]);
    }
  };
  drawGrid(ctx, project);
  if (state.kin) {
    state.kin.obstacle_meshes.forEach((m) => addMesh(m.vertices, m.triangles, "#9aa5ad"));
    const placements = state.kin.placements[state.frame];
    state.kin.robot_meshes.forEach((m, g) => {
      const [x, y, z, qx, qy, qz, qw] = placements[g];
      const R = rotation(qx, qy, qz, qw);
      const world = m.vertices.map((v) => [0, 1, 2].map((i) =>
        R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] + [x, y, z][i]));
      addMesh(world, m.triangles, "#e8833a");
    });
  }
  tris.sort((p, q) => q[0] - p[0]);
  for (const [, a, b, c, fill] of tris) {
    if (a[2] <= 0 || b[2] <= 0 || c[2] <= 0) continue;
    ctx.beginPath();
    ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.lineTo(c[0], c[1]);
    ctx.closePath();
    ctx.fillStyle = fill;
    ctx.strokeStyle = fill;
    ctx.fill();
    ctx.stroke();
  }
  if (state.kin) {
    const nFrames = state.frames.length;
    const raw = state.kin.ee.slice(nFrames).map(project);  // the discrete plan's nodes
    polyline(ctx, raw, "#1565c0", [6, 4]);
    raw.forEach((p) => dotAt(ctx, p, "#1565c0", 2.5));
    polyline(ctx, state.kin.ee.slice(0, nFrames).map(project), "#2e7d32", []);  // smoothed
    dotAt(ctx, project(state.kin.ee[state.frame]), "#2e7d32", 4);
  }
  if (state.request) drawGoal(ctx, project, state.request.goal);
  const t = state.plan ? state.plan.table.t[state.frames[state.frame]] : 0;
  $("time").textContent = `t = ${t.toFixed(2)} s`;
  ctx.fillStyle = "#333";
  ctx.font = "12px sans-serif";
  ctx.fillText("blue dashed: discrete plan; green: smoothed path of the end effector; red: goal"
    + " (its frame, or purple: the cone of its axis)", 10, 18);
  drawPlots(t);
}

// The goal point; with a full pose its frame (x red, y green, z blue, 0.1 m), with an axis goal
// the cone the tool axis must end in (purple, 0.12 m, apex at the point).
const GOAL_AXES = ["#d50000", "#00a000", "#0050ff"];
const CONE_COLOR = "#8e24aa";

function drawGoal(ctx, project, goal) {
  const p = goal.position;
  const at = (v, s) => [p[0] + s * v[0], p[1] + s * v[1], p[2] + s * v[2]];
  if (goal.orientation) {
    const R = rotation(...goal.orientation);
    GOAL_AXES.forEach((color, k) => {
      polyline(ctx, [project(p), project(at([R[0][k], R[1][k], R[2][k]], 0.1))], color, []);
    });
  } else if (goal.axis) {
    const d = norm(goal.axis.direction);
    const tol = goal.axis.angle_tolerance_rad === undefined ? 0.05 : goal.axis.angle_tolerance_rad;
    const length = 0.12;
    const radius = length * Math.tan(Math.min(tol, 1.4));
    // Two unit vectors square to the direction span the cone's rim.
    const e1 = norm(cross(d, Math.abs(d[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0]));
    const e2 = cross(d, e1);
    const rim = [];
    for (let i = 0; i <= 24; i++) {
      const a = (2 * Math.PI * i) / 24;
      const c = at(d, length);
      rim.push([0, 1, 2].map((k) => c[k] + radius * (Math.cos(a) * e1[k] + Math.sin(a) * e2[k])));
    }
    polyline(ctx, rim.map(project), CONE_COLOR, []);
    for (let i = 0; i < 24; i += 6) polyline(ctx, [project(p), project(rim[i])], CONE_COLOR, []);
    polyline(ctx, [project(p), project(at(d, length))], CONE_COLOR, [4, 3]);
  }
  dotAt(ctx, project(p), "#d50000", 6);
}

function drawGrid(ctx, project) {
  ctx.strokeStyle = "#e3e3e3";
  ctx.lineWidth = 1;
  for (let i = -10; i <= 10; i++) {
    const s = i / 10;
    polyline(ctx, [project([s, -1, 0]), project([s, 1, 0])], "#e3e3e3", []);
    polyline(ctx, [project([-1, s, 0]), project([1, s, 0])], "#e3e3e3", []);
  }
}

function polyline(ctx, points, color, dash) {
  ctx.beginPath();
  points.forEach(([x, y, z], i) => (i && z > 0 ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
  ctx.setLineDash(dash);
  ctx.strokeStyle = color;
  ctx.lineWidth = 2;
  ctx.stroke();
  ctx.setLineDash([]);
  ctx.lineWidth = 1;
}

function dotAt(ctx, [x, y], color, r) {
  ctx.beginPath();
  ctx.arc(x, y, r, 0, 2 * Math.PI);
  ctx.fillStyle = color;
  ctx.fill();
}

function installOrbit(canvas) {
  let drag = null;
  canvas.onmousedown = (e) => { drag = [e.clientX, e.clientY, state.az, state.el]; };
  window.onmouseup = () => { drag = null; };
  window.onmousemove = (e) => {
    if (!drag) return;
    state.az = drag[2] - (e.clientX - drag[0]) * 0.01;
    state.el = Math.max(-1.4, Math.min(1.4, drag[3] + (e.clientY - drag[1]) * 0.01));
    draw();
  };
  canvas.onwheel = (e) => {
    e.preventDefault();
    state.dist = Math.max(0.5, Math.min(8, state.dist * (e.deltaY > 0 ? 1.1 : 0.9)));
    draw();
  };
}

// ---- plots ----------------------------------------------------------------------------------
function limitsFor(key, robot, request) {
  const n = robot.dof;
  const sym = (v) => v ? { lo: v.map((x) => -x), hi: v } : null;
  if (key === "q") return { lo: robot.lower, hi: robot.upper };
  if (key === "qd") return sym(request.velocity_limit || robot.velocity_limit);
  if (key === "qdd") return sym(request.acceleration_limit || robot.acceleration_limit);
  return sym(robot.effort_limit || new Array(n).fill(null));
}

// Is the value past its limit (lower or upper; null or infinite: no limit)?
function beyond(v, lower, upper) {
  const tol = 1e-9;
  return (lower !== null && isFinite(lower) && v < lower - tol)
    || (upper !== null && isFinite(upper) && v > upper + tol);
}

// The simulated loop's tracking error per joint (q_ref - q), where the answer has one.
function drawErrorPlot(tNow) {
  const canvas = $("plot-err");
  const sim = state.plan && state.plan.control && state.plan.control.simulated;
  canvas.style.display = sim ? "" : "none";
  if (!sim) return;
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const table = state.plan.table;
  const n = Math.min(sim.q.length, table.q.length);
  const t = sim.t.slice(0, n);
  const rows = sim.q.slice(0, n).map((r, i) => r.map((v, j) => 1000 * (table.q[i][j] - v)));
  let big = 1e-6;
  rows.forEach((r) => r.forEach((v) => { big = Math.max(big, Math.abs(v)); }));
  const X = (x) => 40 + (canvas.width - 50) * x / t[t.length - 1];
  const Y = (y) => canvas.height / 2 - (canvas.height - 40) / 2 * y / big;
  ctx.fillStyle = "#333";
  ctx.font = "12px sans-serif";
  const s = state.plan.control.simulation;
  ctx.fillText(`tracking error, mrad (${state.plan.control.law}; ` +
    (s.safe ? "safe" : "not safe: " + s.advice.slice(0, 40) + "...") + ")", 8, 14);
  ctx.strokeStyle = "#bbb";
  ctx.strokeRect(40, 22, canvas.width - 50, canvas.height - 40);
  ctx.fillText(big.toPrecision(3), 2, 30);
  ctx.fillText((-big).toPrecision(3), 2, canvas.height - 18);
  for (let j = 0; j < rows[0].length; j++) {
    polyline(ctx, rows.map((r, i) => [X(t[i]), Y(r[j]), 1]), COLORS[j % COLORS.length], []);
  }
  polyline(ctx, [[X(tNow), 22, 1], [X(tNow), canvas.height - 18, 1]], "#000", [2, 2]);
}

function drawPlots(tNow) {
  drawErrorPlot(tNow);
  const titles = { q: "q, rad", qd: "qd, rad/s", qdd: "qdd, rad/s^2", tau: "tau, N m" };
  for (const key of Object.keys(titles)) {
    const canvas = $("plot-" + key);
    const ctx = canvas.getContext("2d");
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = "#333";
    ctx.font = "12px sans-serif";
    ctx.fillText(titles[key] + " (dashed: limits)", 8, 14);
    if (!state.plan) continue;
    const robot = state.robots[state.plan.robot] || { dof: state.plan.joint_names.length };
    const t = state.plan.table.t;
    const rows = state.plan.table[key];
    const lim = robot.lower ? limitsFor(key, robot, state.request) : null;
    let lo = Infinity, hi = -Infinity;
    rows.forEach((r) => r.forEach((v) => { lo = Math.min(lo, v); hi = Math.max(hi, v); }));
    if (lim) {
      for (const v of [...lim.lo, ...lim.hi]) {
        if (v !== null && isFinite(v) && Math.abs(v) < 4 * Math.max(Math.abs(lo), Math.abs(hi), 1e-9)) {
          lo = Math.min(lo, v); hi = Math.max(hi, v);
        }
      }
    }
    if (hi - lo < 1e-9) { hi += 1; lo -= 1; }
    const X = (x) => 40 + (canvas.width - 50) * x / t[t.length - 1];
    const Y = (y) => canvas.height - 18 - (canvas.height - 40) * (y - lo) / (hi - lo);
    ctx.strokeStyle = "#bbb";
    ctx.strokeRect(40, 22, canvas.width - 50, canvas.height - 40);
    ctx.fillText(hi.toPrecision(3), 2, 30);
    ctx.fillText(lo.toPrecision(3), 2, canvas.height - 18);
    for (let j = 0; j < rows[0].length; j++) {
      const color = COLORS[j % COLORS.length];
      polyline(ctx, rows.map((r, i) => [X(t[i]), Y(r[j]), 1]), color, []);
      if (lim) {
        for (const v of [lim.lo[j], lim.hi[j]]) {
          if (v !== null && isFinite(v) && v >= lo && v <= hi) {
            polyline(ctx, [[X(0), Y(v), 1], [X(t[t.length - 1]), Y(v), 1]], color, [3, 3]);
          }
        }
        // Rows beyond a limit, in red.
        ctx.fillStyle = "#d00";
        rows.forEach((r, i) => {
          if (beyond(r[j], lim.lo[j], lim.hi[j])) ctx.fillRect(X(t[i]) - 2, Y(r[j]) - 2, 4, 4);
        });
        ctx.fillStyle = "#333";
      }
    }
    polyline(ctx, [[X(tNow), 22, 1], [X(tNow), canvas.height - 18, 1]], "#000", [2, 2]);
  }
}

init().catch((e) => setStatus("error " + e.message));
