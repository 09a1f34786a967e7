// hexcpg dashboard: the robot of the 3D view as three.js objects, from its URDF (parsed by
// view3d.js): each link's boxes, cylinders and spheres, a pivot at each joint.
import * as THREE from "./vendor/three/three.module.js";

export const LEGS = ["L1", "L2", "L3", "R3", "R2", "R1"];
const COLORS = ["#d62728", "#ff7f0e", "#bcbd22", "#2ca02c", "#17becf", "#1f77b4"];  // as app.js
const BODY_COLOR = "#ffa500";
export const FOOT_DOWN_COLOR = "#3ddc5a", FOOT_UP_COLOR = "#dddddd";

function place(obj, origin) {
  obj.position.set(...origin.xyz);
  obj.rotation.set(origin.rpy[0], origin.rpy[1], origin.rpy[2], "ZYX");  // URDF rpy: Rz(y) Ry(p) Rx(r)
}

function meshOf(visual, material) {
  const g = visual.geometry;
  let geo;
  if (g.kind === "box") geo = new THREE.BoxGeometry(...g.size);
  else if (g.kind === "sphere") geo = new THREE.SphereGeometry(g.radius, 16, 12);
  else geo = new THREE.CylinderGeometry(g.radius, g.radius, g.length, 16).rotateX(Math.PI / 2);  // y -> URDF's z
  const mesh = new THREE.Mesh(geo, material);
  place(mesh, visual.origin);
  mesh.castShadow = true;
  return mesh;
}

function materialOf(link, feet) {
  const leg = LEGS.indexOf(link.slice(0, 2));
  if (leg >= 0 && link.endsWith("_foot")) {
    feet[leg] = new THREE.MeshLambertMaterial({ color: FOOT_UP_COLOR });
    return feet[leg];
  }
  return new THREE.MeshLambertMaterial({ color: leg >= 0 ? COLORS[leg] : BODY_COLOR });
}

export function buildRobot(model) {
  const groups = new Map(), feet = new Array(6).fill(null);
  for (const [name, visuals] of model.links) {
    const g = new THREE.Group();
    g.name = name;
    const material = materialOf(name, feet);
    for (const v of visuals) g.add(meshOf(v, material));
    groups.set(name, g);
  }
  const joints = new Map(), children = new Set();
  for (const j of model.joints) {
    const parent = groups.get(j.parent), child = groups.get(j.child);
    if (!parent || !child) throw new Error(`robot.urdf: joint ${j.name} joins a link it does not define`);
    const frame = new THREE.Group(), pivot = new THREE.Group();
    place(frame, j.origin);
    parent.add(frame);
    frame.add(pivot);
    pivot.add(child);
    if (j.type === "revolute" || j.type === "continuous") {
      joints.set(j.name, { pivot, axis: new THREE.Vector3(...j.axis).normalize() });
    }
    children.add(j.child);
  }
  const roots = [...groups.keys()].filter((n) => !children.has(n));
  if (roots.length !== 1) throw new Error(`robot.urdf: ${roots.length} root links (a robot has one)`);
  return { root: groups.get(roots[0]), joints, feet, links: groups.size };
}

