// hexcpg dashboard: the heartbeat's clock. A worker's timer keeps time in a hidden tab, where
// browsers slow the page's own timers to once a second (which would stop the walk).
"use strict";
let timer = null;
onmessage = (ev) => {
  if (timer) clearInterval(timer);
  timer = setInterval(() => postMessage(null), ev.data);  // ev.data: the interval, ms
};
