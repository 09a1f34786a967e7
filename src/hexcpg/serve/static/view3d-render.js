// hexcpg dashboard: the 3D view's renderer, a module worker drawing on the page's canvas
// (an OffscreenCanvas) with three.js, so that a slow GPU or software GL never holds up the
// page's thread: its controls, and the heartbeat that keeps a walk going (three.js itself, 2 MB
// to parse, never loads there). view3d.js sends it the robot (the URDF, parsed), each frame and
// the canvas's pointer and wheel events, which OrbitControls takes from a stand-in element.
import * as THREE from "./vendor/three/three.module.js";
import { OrbitControls } from "./vendor/three/OrbitControls.js";
import { FOOT_DOWN_COLOR, FOOT_UP_COLOR, LEGS, buildRobot } from "./view3d-robot.js";

const PATH_STEP_M = 0.01;  // a point of the path each cm the body moves
const JUMP_S = 0.25;  // frames further apart (a replay's seek) start the path afresh
const CONTACT_RING_M = [0.012, 0.022];  // inner, outer radius of the ring under a foot down
const PATH_POINTS = 4000;  // the path's last points, one each PATH_STEP_M: 40 m of walk
const FLOOR_Z_M = 0.001;  // polygon, rings and path just above the floor (no z-fighting)
const SHADOW_HALF_M = 0.45;  // the shadow camera's half width around the robot
const MIN_FRAME_MS = 33;  // at most ~30 renders a second (frames come at 50 Hz)
const GHOST_COLOR = "#9ad0ff", GHOST_OPACITY = 0.35;  // the pose asked (calibrate.html)
const SOFTWARE_FRAME_MS = 200;  // at most 5 in software GL: each costs the CPU ~20-200 ms (2 cores, loaded)

// -- the scene: floor, light and shadows, support polygon, contacts, path ---------------------
// A software renderer (SwiftShader, llvmpipe: no GPU) draws every pixel on the CPU that the
// page and the server may share: it gets half the resolution (a quarter of the pixels), no
// multisampling, a smaller shadow map and at most one render each SOFTWARE_FRAME_MS.
const NO_WEBGL = "this browser gives no WebGL 2 (turn on hardware acceleration; chrome://gpu says why)";

function probe() {
  const gl = new OffscreenCanvas(1, 1).getContext("webgl2");
  if (!gl) throw new Error(NO_WEBGL);
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
  const lose = gl.getExtension("WEBGL_lose_context");
  if (lose) lose.loseContext();
  return { software: /swiftshader|llvmpipe|softpipe|software/i.test(name) };
}

function buildScene(canvas) {
  const { software } = probe();
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: !software, preserveDrawingBuffer: true });
  renderer.setPixelRatio(software ? 0.5 : 1);
  renderer.setSize(canvas.width, canvas.height, false);
  renderer.shadowMap.enabled = true;
  const scene = new THREE.Scene();
  scene.background = new THREE.Color("#20262c");
  const camera = new THREE.PerspectiveCamera(45, canvas.width / canvas.height, 0.01, 50);
  camera.up.set(0, 0, 1);
  scene.add(new THREE.HemisphereLight("#ffffff", "#404850", 1.6));
  const sun = new THREE.DirectionalLight("#ffffff", 2.0);
  sun.castShadow = true;
  sun.shadow.mapSize.setScalar(software ? 512 : 1024);
  Object.assign(sun.shadow.camera, {
    left: -SHADOW_HALF_M, right: SHADOW_HALF_M, top: SHADOW_HALF_M, bottom: -SHADOW_HALF_M, near: 0.1, far: 4,
  });
  scene.add(sun, sun.target);
  const floor = new THREE.Mesh(new THREE.PlaneGeometry(60, 60), new THREE.MeshLambertMaterial({ color: "#59636d" }));
  floor.receiveShadow = true;
  const grid = new THREE.GridHelper(4, 40, "#7d8894", "#6a747e");
  grid.rotation.x = Math.PI / 2;  // three's grid lies in x-z; ours in x-y
  grid.position.z = FLOOR_Z_M / 2;
  scene.add(floor, grid);
  return { renderer, scene, camera, sun, grid, software };
}

function buildMarks(scene) {
  const flat = (color, opacity) =>
    new THREE.MeshBasicMaterial({ color, transparent: opacity < 1, opacity, side: THREE.DoubleSide, depthWrite: false });
  const poly = new THREE.BufferGeometry();
  poly.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * 6), 3));
  poly.setIndex([0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5]);  // a fan over the (convex) polygon's corners
  const support = new THREE.Mesh(poly, flat("#50c878", 0.3));
  const edge = new THREE.BufferGeometry();  // the same corners, unindexed: the loop around them
  edge.setAttribute("position", poly.attributes.position);
  const outline = new THREE.LineLoop(edge, new THREE.LineBasicMaterial({ color: "#50c878" }));
  const ring = new THREE.MeshBasicMaterial({ color: FOOT_DOWN_COLOR, side: THREE.DoubleSide });  // over the polygon
  const rings = LEGS.map(() => new THREE.Mesh(new THREE.RingGeometry(...CONTACT_RING_M, 24), ring));
  const pathGeo = new THREE.BufferGeometry();
  pathGeo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * PATH_POINTS), 3));
  pathGeo.setDrawRange(0, 0);
  const path = new THREE.Line(pathGeo, new THREE.LineBasicMaterial({ color: "#f4e04d" }));
  for (const m of [support, outline, ...rings, path]) {
    m.frustumCulled = false;
    m.visible = false;
    scene.add(m);
  }
  return { support, outline, poly, rings, path, pathGeo, n: 0 };
}

// -- where the body is: the feet down hold still on the floor (or the IMU's yaw) -----------
// A foot on the ground does not move in the world, so between two frames the feet down in
// both give the body's turn (a 2D fit of their spread) and its shift (their centroid).
function odometry(odo, f) {
  const feet = f.legs.map((leg) => leg[leg.length - 1]);
  const imuYaw = f.rpy ? f.rpy[2] : null;
  if (odo.t === null || f.t < odo.t || f.t - odo.t > JUMP_S) {
    Object.assign(odo, { x: 0, y: 0, psi: imuYaw === null ? 0 : imuYaw, fresh: true });
  } else {
    const both = [0, 1, 2, 3, 4, 5].filter((i) => f.contact[i] && odo.down[i]);
    let psi = imuYaw === null ? odo.psi : imuYaw;
    if (both.length) {
      const mean = (pts) => [0, 1].map((k) => both.reduce((s, i) => s + pts[i][k], 0) / both.length);
      const cp = mean(odo.feet), cc = mean(feet);
      let s = 0, c = 0;
      for (const i of both) {
        const ax = odo.feet[i][0] - cp[0], ay = odo.feet[i][1] - cp[1], bx = feet[i][0] - cc[0], by = feet[i][1] - cc[1];
        s += ax * by - ay * bx; c += ax * bx + ay * by;
      }
      if (imuYaw === null && both.length >= 2) psi = odo.psi - Math.atan2(s, c);  // the feet turn back as the body turns
      const rot = (a, p) => [Math.cos(a) * p[0] - Math.sin(a) * p[1], Math.sin(a) * p[0] + Math.cos(a) * p[1]];
      const before = rot(odo.psi, cp), now = rot(psi, cc);
      odo.x += before[0] - now[0];
      odo.y += before[1] - now[1];
    }
    odo.psi = psi;
    odo.fresh = false;
  }
  Object.assign(odo, { t: f.t, feet, down: f.contact.slice() });
}

// -- one frame: the body placed on the floor, and the floor's marks ------------------------------
function turn(robot, q) {
  q.forEach((row, i) => row.forEach((v, k) => {
    const j = robot.joints.get(`${LEGS[i]}_j${k + 1}`);
    if (j && v !== null) j.pivot.quaternion.setFromAxisAngle(j.axis, v);
  }));
}

// a frame's ghost: the same robot, pale and see-through, in another pose on the same body
function ghostOf(view) {
  if (!view.ghost) {
    view.ghost = buildRobot(view.model);
    const pale = new THREE.MeshBasicMaterial({ color: GHOST_COLOR, transparent: true, opacity: GHOST_OPACITY, depthWrite: false });
    view.ghost.root.traverse((obj) => { if (obj.isMesh) { obj.material = pale; obj.castShadow = false; } });
    view.world.scene.add(view.ghost.root);
  }
  return view.ghost;
}

function pose(view, f) {
  const { robot, marks, world, odo } = view;
  odometry(odo, f);
  turn(robot, f.q);
  const tilt = new THREE.Quaternion().setFromEuler(new THREE.Euler(f.rpy ? f.rpy[0] : 0, f.rpy ? f.rpy[1] : 0, 0, "ZYX"));
  const feet = f.legs.map((leg) => new THREE.Vector3(...leg[leg.length - 1]).applyQuaternion(tilt));
  const down = feet.filter((_, i) => f.contact[i]);
  const height = -Math.min(...(down.length ? down : feet).map((p) => p.z));  // the floor under the feet down
  const yaw = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), odo.psi);
  const at = new THREE.Vector3(odo.x, odo.y, height);
  robot.root.position.copy(at);
  robot.root.quaternion.copy(yaw).multiply(tilt);
  robot.root.visible = true;
  if (f.ghost) {
    const ghost = ghostOf(view);
    turn(ghost, f.ghost);
    ghost.root.position.copy(robot.root.position);
    ghost.root.quaternion.copy(robot.root.quaternion);
  }
  robot.feet.forEach((mat, i) => mat && mat.color.set(f.contact[i] ? FOOT_DOWN_COLOR : FOOT_UP_COLOR));
  marks.rings.forEach((r, i) => {
    const p = feet[i].applyQuaternion(yaw).add(at);
    r.visible = !!f.contact[i];
    r.position.set(p.x, p.y, 2 * FLOOR_Z_M);
  });
  markSupport(marks, f.support || [], odo);
  addPath(marks, odo);
  follow(world, at);
}

function markSupport(marks, corners, odo) {
  const c = Math.cos(odo.psi), s = Math.sin(odo.psi), pos = marks.poly.attributes.position;
  for (let k = 0; k < 6; k++) {
    const p = corners[Math.min(k, corners.length - 1)] || [0, 0];  // fewer than 6 corners: the last repeats
    pos.setXYZ(k, odo.x + c * p[0] - s * p[1], odo.y + s * p[0] + c * p[1], FLOOR_Z_M);
  }
  pos.needsUpdate = true;
  marks.support.visible = marks.outline.visible = corners.length >= 3;
}

function addPath(marks, odo) {
  const path = marks.pathGeo.attributes.position;
  if (odo.fresh) marks.n = 0;
  const last = marks.n ? [path.getX(marks.n - 1), path.getY(marks.n - 1)] : null;
  if (last && Math.hypot(odo.x - last[0], odo.y - last[1]) < PATH_STEP_M) return;
  if (marks.n === PATH_POINTS) { path.array.copyWithin(0, 3); marks.n -= 1; }
  path.setXYZ(marks.n++, odo.x, odo.y, FLOOR_Z_M);
  path.needsUpdate = true;
  marks.pathGeo.setDrawRange(0, marks.n);
  marks.path.visible = marks.n >= 2;
}

function follow(world, at) {
  // the camera keeps its offset from the robot (orbit and zoom are the user's), the light its own
  const { camera, controls } = world;
  const shift = new THREE.Vector3(at.x, at.y, controls.target.z).sub(controls.target);
  camera.position.add(shift);
  controls.target.add(shift);
  controls.update();
  world.sun.position.set(at.x + 0.6, at.y + 0.35, 1.4);
  world.sun.target.position.set(at.x, at.y, 0);
  world.grid.position.set(Math.round(at.x * 10) / 10, Math.round(at.y * 10) / 10, FLOOR_Z_M / 2);
}

function feetBody(robot) {
  robot.root.updateMatrixWorld(true);
  const inv = robot.root.matrixWorld.clone().invert();
  return LEGS.map((leg) => {
    const foot = robot.root.getObjectByName(`${leg}_foot`);
    return foot ? foot.getWorldPosition(new THREE.Vector3()).applyMatrix4(inv).toArray() : null;
  });
}

// -- the camera: OrbitControls on a stand-in for the page's canvas ------------------------------
// (the page forwards the canvas's pointer, wheel and key events; those of its document after a
// press on the canvas go to the stand-in's ownerDocument, as OrbitControls listens there)
class CanvasStandIn extends THREE.EventDispatcher {
  constructor(rect) {
    super();
    this.rect = rect;
    this.style = {};
    this.ownerDocument = new THREE.EventDispatcher();
  }
  get clientWidth() { return this.rect.width; }
  get clientHeight() { return this.rect.height; }
  getBoundingClientRect() { return { ...this.rect, right: this.rect.left + this.rect.width, bottom: this.rect.top + this.rect.height }; }
  setPointerCapture() {}
  releasePointerCapture() {}
}

function buildControls(camera, rect) {
  const element = new CanvasStandIn(rect);
  camera.position.set(-0.45, -0.55, 0.42);
  const controls = new OrbitControls(camera, element);
  controls.target.set(0, 0, 0.08);
  controls.minDistance = 0.15;
  controls.maxDistance = 6;
  controls.update();
  return { controls, element };
}

function forward(view, m) {
  if (m.rect) view.world.element.rect = m.rect;
  const target = m.toDocument ? view.world.element.ownerDocument : view.world.element;
  target.dispatchEvent({ ...m.event, preventDefault() {} });
}

// -- the worker's messages ---------------------------------------------------------------------
let view = null;

function init(m) {
  const world = buildScene(m.canvas);
  Object.assign(world, buildControls(world.camera, m.rect));
  const robot = buildRobot({ links: new Map(m.model.links), joints: m.model.joints });
  const marks = buildMarks(world.scene);
  world.scene.add(robot.root);
  // every shader compiled and every pipeline built now, the shadows' too, with all in sight: in
  // software GL that is seconds of the GPU process, better spent before a walk than in its first frame
  const marked = [marks.support, marks.outline, ...marks.rings, marks.path];
  for (const obj of marked) obj.visible = true;
  marks.pathGeo.setDrawRange(0, 2);
  world.renderer.render(world.scene, world.camera);
  for (const obj of [...marked, robot.root]) obj.visible = false;  // until the first frame says where
  marks.pathGeo.setDrawRange(0, 0);
  const odo = { t: null, x: 0, y: 0, psi: 0, feet: null, down: null, fresh: true };
  const model = { links: new Map(m.model.links), joints: m.model.joints };
  view = { world, robot, marks, odo, model, ghost: null, renders: 0, t: null, last: -Infinity, timer: null };
  world.controls.addEventListener("change", redraw);
  postMessage({ type: "ready", links: robot.links, joints: robot.joints.size, software: world.software });
  redraw();
}

// one render for whatever came since the last, at most one each MIN_FRAME_MS (a render blocks
// this worker while the GPU, or the CPU in software, catches up; the messages wait meanwhile)
function redraw() {
  if (view.timer !== null) return;
  const wait = Math.max(0, view.last + (view.world.software ? SOFTWARE_FRAME_MS : MIN_FRAME_MS) - performance.now());
  view.timer = setTimeout(draw, wait);
}

function draw() {
  view.timer = null;
  const t0 = performance.now();
  view.last = t0;
  view.world.renderer.render(view.world.scene, view.world.camera);
  view.renders += 1;
  const o = view.odo, ms = performance.now() - t0;
  postMessage({ type: "rendered", renders: view.renders, t: view.t, ms, pathPoints: view.marks.n, pose: [o.x, o.y, o.psi], ghost: view.ghost !== null });
}

onmessage = (ev) => {
  const m = ev.data;
  try {
    if (m.type === "init") init(m);
    else if (!view) return;
    else if (m.type === "frame") { pose(view, m.frame); view.t = m.frame.t; redraw(); }
    else if (m.type === "event") forward(view, m);
    else if (m.type === "feet") {
      postMessage({ type: "feet", id: m.id, which: m.which, feet: feetBody(view.robot), ghost: view.ghost ? feetBody(view.ghost) : null });
    }
  } catch (e) {
    postMessage({ type: "error", message: String(e && e.message ? e.message : e) });
  }
};
