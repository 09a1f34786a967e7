// hexcpg dashboard: drive the walk from the keyboard and a gamepad (issue 25), through the page's
// one WebSocket (window.hexcpg.send) and so through the same commands as a `--commands -` line,
// kept in the limits the server sends in hello.limits (hexcpg.locomotion.config.LIMITS).
//
//   keyboard  ArrowUp/W, ArrowDown/S  stroke (step_length) +-0.01 m
//             ArrowLeft/A, ArrowRight/D  heading +-0.1 rad (left is +)
//             Q / E  yaw rate +-0.1 rad/s (left is +)          Space  stop (at the stand)
//   gamepad   (the browser's Gamepad API, standard mapping) hold the dead-man button (LB, 4) to
//             drive: it starts a walk; the left stick's forward stroke and heading, the right
//             stick's yaw rate; releasing it, or losing the gamepad, stops at the stand
//   the page  losing its focus (blur, a hidden tab) stops at the stand
"use strict";
(function () {
  const KEY_STEP = { step_length: 0.01, heading: 0.1, yaw_rate: 0.1 };  // m, rad, rad/s a press
  const KEYS = {
    ArrowUp: ["step_length", 1], KeyW: ["step_length", 1], ArrowDown: ["step_length", -1], KeyS: ["step_length", -1],
    ArrowLeft: ["heading", 1], KeyA: ["heading", 1], ArrowRight: ["heading", -1], KeyD: ["heading", -1],
    KeyQ: ["yaw_rate", 1], KeyE: ["yaw_rate", -1],
  };
  const DEADMAN_BUTTON = 4;  // standard mapping: the left shoulder button
  const DEAD_ZONE = 0.15;  // a stick within 15 % of its centre is centred (worn sticks rest off it)
  const STICK_FULL = { step_length: 0.1, heading: Math.PI / 2, yaw_rate: 1.0 };  // a stick pushed fully
  const POLL_MS = 10;  // the gamepad read every 10 ms: a released dead-man is seen within it
  const FIELDS = { step_length: "step-length", heading: "heading", yaw_rate: "yaw-rate" };
  const drive = { step_length: null, heading: null, yaw_rate: null, sent: [], stops: [], deadman: false, gamepad: null };
  window.hexcpgDrive = drive;
  const hx = () => window.hexcpg;
  const inControl = () => !!(hx() && hx().control && hx().control.you);

  function limits(key) {
    const h = hx() && hx().hello;
    return (h && h.limits && h.limits[key]) || [-Infinity, Infinity];
  }
  function current(key) {
    if (drive[key] === null) {
      const h = hx() && hx().hello;
      const c = h && h.config;
      // the configured value; a stroke left to the preset is the one the server says a walk starts with
      drive[key] = c && Number.isFinite(c[key]) ? c[key] : key === "step_length" && h ? h.stroke_m : 0;
    }
    return drive[key];
  }
  function send(obj) {
    if (!hx() || !hx().connected || !inControl()) return false;
    hx().send(obj);
    drive.sent.push(obj);
    return true;
  }
  const lastSent = {};  // per key, the value the walk under way was last sent
  function set(key, value) {
    const [lo, hi] = limits(key);
    const v = Math.round(1000 * Math.min(hi, Math.max(lo, value))) / 1000;  // mm, mrad: no float dust
    if (v === current(key)) return;
    drive[key] = v;
    const field = document.getElementById(FIELDS[key]);
    if (field) field.value = String(v);  // the page's own fields show what is driven
    flush();
  }
  // what was driven goes to the walk under way (or to the next one, once it walks)
  function flush() {
    if (!hx() || !hx().walking) {
      for (const key in FIELDS) lastSent[key] = undefined;
      return;
    }
    for (const key in FIELDS) {
      if (drive[key] !== null && drive[key] !== lastSent[key] && send({ [key]: drive[key] })) lastSent[key] = drive[key];
    }
  }
  function stop(why) {
    drive.stops.push({ why: why, t: performance.now() });
    if (hx() && hx().walking) send({ stop: true });
    for (const key in FIELDS) drive[key] = null;  // the next walk starts from the configured values
  }

  document.addEventListener("keydown", (ev) => {
    const tag = ev.target && ev.target.tagName;
    if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA" || ev.altKey || ev.ctrlKey || ev.metaKey) return;
    if (ev.code === "Space") {
      ev.preventDefault();
      stop("space");
      return;
    }
    const k = KEYS[ev.code];
    if (!k) return;
    ev.preventDefault();
    set(k[0], current(k[0]) + k[1] * KEY_STEP[k[0]]);
  });
  // a page being closed or left fires pagehide before it turns hidden: its lost connection stops
  // the walk at the stand, and the server records that as its reason, not a stop from this page
  let unloading = false;
  window.addEventListener("pagehide", () => { unloading = true; });
  window.addEventListener("pageshow", () => { unloading = false; });
  window.addEventListener("blur", () => { if (!unloading) stop("page focus lost"); });
  document.addEventListener("visibilitychange", () => { if (document.hidden && !unloading) stop("page hidden"); });

  function axis(pad, i) {
    const v = pad.axes[i] || 0;
    return Math.abs(v) < DEAD_ZONE ? 0 : v;
  }
  function release(why) {
    if (!drive.deadman) return;
    drive.deadman = false;
    stop(why);
  }
  function pollGamepad() {
    flush();
    const pads = navigator.getGamepads ? Array.from(navigator.getGamepads() || []) : [];
    const pad = pads.find((p) => p && p.connected);
    drive.gamepad = pad ? pad.id : null;
    if (!pad) return release("gamepad lost");
    const button = pad.buttons[DEADMAN_BUTTON];
    if (!(button && button.pressed)) return release("dead-man released");
    if (!drive.deadman) {
      drive.deadman = true;
      if (!hx().walking) send({ walk: true });
    }
    set("step_length", Math.max(0, -axis(pad, 1)) * STICK_FULL.step_length);  // stick up is -1
    set("heading", -axis(pad, 0) * STICK_FULL.heading);  // stick left is -1, a heading to the left +
    set("yaw_rate", -axis(pad, 2) * STICK_FULL.yaw_rate);
  }
  window.addEventListener("gamepaddisconnected", () => release("gamepad lost"));
  setInterval(pollGamepad, POLL_MS);
})();
