// hexcpg dashboard: the robot in 3D with three.js (vendored: static/vendor/three, see its README).
// The robot is the URDF the export writes (GET robot.urdf), parsed here; a worker
// (view3d-render.js) draws it on this page's canvas, turned at its joints {leg}_j{k} by each
// frame's q (rad), and places it on the floor. This file only checks for WebGL, reads the URDF,
// and hands the worker the frames and the canvas's pointer, wheel and key events (OrbitControls
// runs there): three.js never loads on this page's thread, whose heartbeat keeps a walk going.

const $ = (id) => document.getElementById(id);
const state = window.hexcpg;  // app.js (a classic script, run before this module)
// what the view did, for a look from the console (and the tests): drawnT is the time of the last
// frame drawn, renders how many renders there were, pose the body's [x, y, yaw] on the floor, ghost
// whether a second, pale robot is drawn in a frame's ghost pose (a calibration's pose asked)
const view = { ready: false, error: null, renders: 0, drawnT: null, links: 0, joints: 0, pathPoints: 0, pose: null, ghost: false };
state.view3d = view;

function fail(text) {
  view.error = text;
  const box = $("view3d-status");
  box.textContent = "3D view off: " + text + " (the rest of the dashboard works)";
  box.hidden = false;
  $("robot").hidden = true;
}

function canOffload() {
  // the worker checks for WebGL 2 itself (a context made here would cost this thread a GPU
  // round trip, a long task on a loaded machine)
  return "transferControlToOffscreen" in HTMLCanvasElement.prototype && typeof Worker === "function";
}

// -- the URDF: links (visuals) and joints, as plain data ---------------------------------
const numbers = (text, n) => {
  const v = (text || "").trim().split(/\s+/).filter((s) => s !== "").map(Number);
  if (v.length !== n || !v.every(Number.isFinite)) throw new Error(`robot.urdf: "${text}" is not ${n} numbers`);
  return v;
};
const childOf = (el, tag) => [...el.children].find((c) => c.tagName === tag) || null;

function originOf(el) {
  const o = childOf(el, "origin");
  return {
    xyz: o && o.hasAttribute("xyz") ? numbers(o.getAttribute("xyz"), 3) : [0, 0, 0],
    rpy: o && o.hasAttribute("rpy") ? numbers(o.getAttribute("rpy"), 3) : [0, 0, 0],
  };
}

function visualOf(el) {
  const g = childOf(el, "geometry");
  const shape = g && [...g.children][0];
  if (!shape) return null;
  const num = (name) => numbers(shape.getAttribute(name), 1)[0];
  const geometry = { kind: shape.tagName };
  if (shape.tagName === "box") geometry.size = numbers(shape.getAttribute("size"), 3);
  else if (shape.tagName === "cylinder") { geometry.radius = num("radius"); geometry.length = num("length"); }
  else if (shape.tagName === "sphere") geometry.radius = num("radius");
  else return null;  // a mesh: the export writes none
  return { origin: originOf(el), geometry };
}

export function parseUrdf(text) {
  const doc = new DOMParser().parseFromString(text, "application/xml");
  const root = doc.documentElement;
  if (doc.getElementsByTagName("parsererror").length || root.tagName !== "robot") {
    throw new Error("robot.urdf is not a URDF <robot>");
  }
  const links = new Map(), joints = [];
  for (const el of root.children) {
    if (el.tagName === "link") {
      links.set(el.getAttribute("name"), [...el.children].filter((c) => c.tagName === "visual").map(visualOf).filter(Boolean));
    } else if (el.tagName === "joint") {
      const axis = childOf(el, "axis");
      joints.push({
        name: el.getAttribute("name"),
        type: el.getAttribute("type"),
        parent: childOf(el, "parent").getAttribute("link"),
        child: childOf(el, "child").getAttribute("link"),
        origin: originOf(el),
        axis: axis ? numbers(axis.getAttribute("xyz"), 3) : [1, 0, 0],  // URDF's default axis
      });
    }
  }
  return { name: root.getAttribute("name"), links, joints };
}

async function loadModel() {
  const r = await fetch("robot.urdf", { cache: "no-store" });
  const text = await r.text();
  if (!r.ok) throw new Error(`the server has no robot.urdf: ${text.trim()}`);
  return parseUrdf(text);
}

// -- the canvas's events, for OrbitControls in the worker -------------------------------------
const EVENT_KEYS = ["type", "pointerId", "pointerType", "button", "clientX", "clientY", "pageX", "pageY",
  "deltaX", "deltaY", "deltaMode", "ctrlKey", "metaKey", "shiftKey", "key", "code"];

function forwardEvents(canvas, worker) {
  const rect = () => { const r = canvas.getBoundingClientRect(); return { left: r.left, top: r.top, width: r.width, height: r.height }; };
  const send = (e, toDocument) => {
    const event = Object.fromEntries(EVENT_KEYS.filter((k) => e[k] !== undefined).map((k) => [k, e[k]]));
    worker.postMessage({ type: "event", event, toDocument, rect: e.type === "pointerdown" ? rect() : undefined });
  };
  let dragging = false;
  canvas.addEventListener("pointerdown", (e) => { dragging = true; send(e, false); });
  canvas.addEventListener("pointercancel", (e) => send(e, false));
  canvas.addEventListener("contextmenu", (e) => { e.preventDefault(); send(e, false); });
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); send(e, false); }, { passive: false });
  window.addEventListener("pointermove", (e) => { if (dragging) send(e, true); });
  window.addEventListener("pointerup", (e) => { if (dragging) { dragging = false; send(e, true); } });
  canvas.style.touchAction = "none";
  return rect();
}

function startWorker(canvas, model) {
  const worker = new Worker("static/view3d-render.js", { type: "module" });
  const offscreen = canvas.transferControlToOffscreen();
  const asks = new Map();
  let asked = 0;
  worker.onmessage = (ev) => {
    const m = ev.data;
    if (m.type === "ready") Object.assign(view, { ready: true, links: m.links, joints: m.joints, software: m.software });
    else if (m.type === "rendered") {
      Object.assign(view, { renders: m.renders, drawnT: m.t, renderMs: m.ms, pathPoints: m.pathPoints, pose: m.pose });
      view.ghost = m.ghost;
    } else if (m.type === "feet") { asks.get(m.id)(m.which === "ghost" ? m.ghost : m.feet); asks.delete(m.id); }
    else if (m.type === "error") fail(m.message);
  };
  worker.onerror = (e) => fail("the renderer failed: " + (e.message || "no WebGL 2 in a worker"));
  const rect = forwardEvents(canvas, worker);
  const plain = { name: model.name, links: [...model.links], joints: model.joints };
  worker.postMessage({ type: "init", canvas: offscreen, model: plain, rect }, [offscreen]);
  // the URDF's feet in the body frame, m (6, 3): a test holds them to the frame's own kinematics
  // (and the ghost's, the pose a calibration asks: calibrate.html)
  const feet = (which) => new Promise((done) => { asked += 1; asks.set(asked, done); worker.postMessage({ type: "feet", id: asked, which }); });
  view.feetBody = () => feet("robot");
  view.ghostFeetBody = () => feet("ghost");
  return worker;
}

async function start() {
  if (!canOffload()) { fail("this browser cannot draw a canvas from a worker (OffscreenCanvas)"); return; }
  let model;
  try {
    model = await loadModel();
  } catch (e) {
    fail(String(e && e.message ? e.message : e));
    return;
  }
  view.robot = model.name;
  const worker = startWorker($("robot"), model);
  view.frame = (f) => {
    if (!f.q) return;
    const frame = { t: f.t, q: f.q, legs: f.legs, contact: f.contact, rpy: f.rpy, support: f.support, ghost: f.ghost };
    worker.postMessage({ type: "frame", frame });
  };
  if (state.last) view.frame(state.last);
}

start();
