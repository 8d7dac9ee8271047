// clraster view: the page. It keeps the camera (an orbit around a target), the
// variants and what is shown; it sends them to the server over a WebSocket and shows
// the pictures that come back. The server renders; nothing here draws the scene.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { setup: null, orbit: null, home: null, preview: false, divider: 0.5,
                pending: [], meta: null, urls: [], frames: 0, fpsStart: performance.now() };
let socket = null;

// --- vectors --------------------------------------------------------------------
const sub = (a, b) => a.map((v, i) => v - b[i]);
const add = (a, b) => a.map((v, i) => v + b[i]);
const scale = (a, s) => a.map((v) => v * s);
const dot = (a, b) => a.reduce((s, v, i) => s + v * b[i], 0);
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                         a[0] * b[1] - a[1] * b[0]];
const norm = (a) => { const l = Math.hypot(...a); return l > 0 ? scale(a, 1 / l) : a; };

// --- the camera: an orbit (distance, azimuth, elevation) about a target ----------
function orbitOf(camera) {
  const up = norm(camera.up);
  const d = sub(camera.eye, camera.target);
  const distance = Math.hypot(...d);
  let flat = sub(d, scale(up, dot(d, up)));
  if (Math.hypot(...flat) < 1e-9 * distance) flat = cross(up, [1, 0, 0]);
  if (Math.hypot(...flat) < 1e-9) flat = cross(up, [0, 0, 1]);
  const z = norm(flat), x = cross(up, z);
  return { target: camera.target.slice(), distance, up, x, z, fov_y: camera.fov_y,
           azimuth: 0, elevation: Math.asin(Math.max(-1, Math.min(1, dot(d, up) / distance))),
           home: camera, moved: false };
}

function cameraOf(o) {
  if (!o.moved) return o.home;  // the scene's camera exactly, not its orbit's rounding
  const ce = Math.cos(o.elevation), se = Math.sin(o.elevation);
  const dir = add(scale(add(scale(o.x, Math.sin(o.azimuth)), scale(o.z, Math.cos(o.azimuth))),
                        ce), scale(o.up, se));
  return { eye: add(o.target, scale(dir, o.distance)), target: o.target.slice(),
           up: o.up.slice(), fov_y: o.fov_y };
}

function orbit(dAzimuth, dElevation) {
  const o = state.orbit, limit = Math.PI / 2 - 0.01;
  o.moved = true;
  o.azimuth -= dAzimuth;
  o.elevation = Math.max(-limit, Math.min(limit, o.elevation + dElevation));
}

function pan(dx, dy) {  // in fractions of the view's height
  const o = state.orbit, cam = cameraOf(o);
  o.moved = true;
  const forward = norm(sub(cam.target, cam.eye));
  const right = norm(cross(forward, o.up)), upward = cross(right, forward);
  const span = 2 * o.distance * Math.tan((o.fov_y * Math.PI) / 360);
  o.target = add(o.target, add(scale(right, -dx * span), scale(upward, dy * span)));
}

function zoom(factor) { state.orbit.distance *= factor; state.orbit.moved = true; }

// --- the controls ---------------------------------------------------------------
const EXTRA_CHOICES = { spp: [1, 4, 9, 16], max_aniso: [1, 2, 4, 8, 16] };

function variantControls(fieldset, suffix) {
  for (const option of state.setup.options) {
    let choices = option.choices.length ? option.choices.slice() : EXTRA_CHOICES[option.name];
    if (!choices) continue;
    if (option.default === null) choices = [null, ...choices];
    fieldset.append(selectFor(`${option.name}${suffix}`, option.name, choices,
                              option.default, option.help));
  }
  fieldset.append(selectFor(`max_aniso${suffix}`, "max_aniso", EXTRA_CHOICES.max_aniso, 16,
                            "the most probes of the aniso filter (every textured material)"));
  if (state.setup.textured.length) {
    fieldset.append(selectFor(`mapping_mesh${suffix}`, "mapping of",
                              state.setup.textured.map((m) => m.index), state.setup.textured[0].index,
                              "the textured mesh whose mapping is chosen",
                              state.setup.textured.map((m) => m.name)));
    fieldset.append(selectFor(`mapping${suffix}`, "mapping", state.setup.mappings,
                              state.setup.mappings[0], "a projection fitted to the mesh's bounds"));
  }
}

function selectFor(id, label, choices, chosen, help, names) {
  const wrap = document.createElement("label");
  wrap.textContent = label;
  wrap.title = help || "";
  const select = document.createElement("select");
  select.id = id;
  choices.forEach((c, i) => {
    const option = document.createElement("option");
    option.value = JSON.stringify(c);
    option.textContent = names ? names[i] : c === null ? "material's own" : String(c);
    if (c === chosen) option.selected = true;
    select.append(option);
  });
  select.addEventListener("change", () => request(false));
  wrap.append(select);
  return wrap;
}

function variant(suffix) {
  const out = {};
  for (const option of state.setup.options) {
    const select = $(`${option.name}${suffix}`);
    if (select) out[option.name] = JSON.parse(select.value);
  }
  if (out.filter === null) delete out.filter;
  out.max_aniso = JSON.parse($(`max_aniso${suffix}`).value);
  const mapping = $(`mapping${suffix}`);
  if (mapping && mapping.selectedIndex > 0) {
    out.mapping = { mesh: JSON.parse($(`mapping_mesh${suffix}`).value),
                    projection: JSON.parse(mapping.value) };
  }
  return out;
}

function currentRequest(preview) {
  const compare = $("compare").value;
  return { type: "view", camera: cameraOf(state.orbit), a: variant(""),
           b: compare === "off" ? null : variant("-b"), compare,
           channel: JSON.parse($("channel").value), preview };
}

function request(preview) {
  if (!socket || socket.readyState !== WebSocket.OPEN || !state.orbit) return;
  socket.send(JSON.stringify(currentRequest(preview)));
}

// --- the socket -----------------------------------------------------------------
function showError(message) {
  $("error").textContent = message;
  $("error").hidden = false;
}

function connect() {
  socket = new WebSocket(`ws://${location.host}/ws`);
  socket.binaryType = "blob";
  socket.onopen = () => socket.send(JSON.stringify({ type: "setup" }));
  socket.onclose = () => showError("the connection to clraster view was lost: is the " +
                                   "server still running? Reload the page once it is.");
  socket.onmessage = (event) => {
    if (typeof event.data !== "string") { picture(event.data); return; }
    const message = JSON.parse(event.data);
    if (message.type === "setup") setup(message);
    else if (message.type === "error") showError(message.message);
    else if (message.type === "frame") { state.meta = message; state.pending = []; }
  };
}

function setup(message) {
  const first = state.setup === null;
  state.setup = message;
  $("error").hidden = true;
  $("scene-name").textContent = message.scene;
  if (first) {
    const channel = $("channel");
    message.channels.forEach((c) => {
      const o = document.createElement("option");
      o.value = JSON.stringify(c); o.textContent = c; channel.append(o);
    });
    channel.addEventListener("change", () => request(false));
    variantControls($("variant-a"), "");
    variantControls($("variant-b"), "-b");
    state.home = message.camera;
    state.orbit = orbitOf(message.camera);
  }
  request(false);
}

function picture(blob) {
  const meta = state.meta;
  if (!meta) return;
  state.pending.push(blob);
  if (state.pending.length < meta.pictures) return;
  const type = meta.format === "png" ? "image/png" : "image/jpeg";
  const urls = state.pending.map((b) => URL.createObjectURL(new Blob([b], { type })));
  state.urls.forEach((u) => URL.revokeObjectURL(u));
  state.urls = urls;
  const a = $("picture-a"), b = $("picture-b");
  a.src = meta.compare === "difference" ? urls[2] : urls[0];
  b.hidden = meta.compare !== "split";
  $("divider").hidden = meta.compare !== "split";
  if (meta.compare === "split") { b.src = urls[1]; placeDivider(); }
  a.width = state.setup.resolution[0];  // preview pictures are shown at full size
  a.dataset.preview = meta.preview;
  a.dataset.frames = (Number(a.dataset.frames || 0) + 1).toString();
  $("error").hidden = true;
  frameInfo(meta);
  state.meta = null;
}

function frameInfo(meta) {
  state.frames += 1;
  const now = performance.now(), seconds = (now - state.fpsStart) / 1000;
  const fps = seconds > 0 ? state.frames / seconds : 0;
  if (seconds > 2) { state.frames = 0; state.fpsStart = now; }
  const a = meta.frames[0];
  $("timing").textContent = `A: ${a.ms.toFixed(1)} ms at ${meta.size.join("x")}` +
    (meta.preview ? " (preview)" : "") + (meta.frames[1] ? `; B: ${meta.frames[1].ms.toFixed(1)} ms` : "") +
    `; ${fps.toFixed(1)} frames/s shown`;
  $("stages").replaceChildren(...Object.entries(a.stages).map(([k, v]) => {
    const row = document.createElement("tr");
    row.innerHTML = `<td>${k}</td><td>${v.toFixed(2)} ms</td>`;
    return row;
  }));
  $("variant-key").textContent = a.variant;
  $("variant-key-b-line").hidden = !meta.frames[1];
  if (meta.frames[1]) $("variant-key-b").textContent = meta.frames[1].variant;
  $("camera-toml").textContent = meta.camera_toml;
}

// --- mouse, wheel, keys ---------------------------------------------------------
function placeDivider() {
  const percent = (state.divider * 100).toFixed(2);
  $("picture-b").style.clipPath = `inset(0 0 0 ${percent}%)`;
  $("divider").style.left = `${percent}%`;
}

function bindInput() {
  const stage = $("stage");
  let drag = null;
  stage.addEventListener("contextmenu", (e) => e.preventDefault());
  stage.addEventListener("pointerdown", (e) => {
    stage.focus();
    const onDivider = e.target === $("divider");
    drag = { x: e.clientX, y: e.clientY, divider: onDivider,
             pan: e.shiftKey || e.button === 2 || e.button === 1 };
    stage.setPointerCapture(e.pointerId);
  });
  stage.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const rect = $("frames").getBoundingClientRect();
    if (drag.divider) {
      state.divider = Math.max(0, Math.min(1, (e.clientX - rect.left) / rect.width));
      placeDivider();
      return;
    }
    const dx = (e.clientX - drag.x) / rect.height, dy = (e.clientY - drag.y) / rect.height;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) pan(dx, dy); else orbit(dx * Math.PI, dy * Math.PI);
    state.preview = true;
    request(true);
  });
  const release = () => {
    if (drag && !drag.divider && state.preview) { state.preview = false; request(false); }
    drag = null;
  };
  stage.addEventListener("pointerup", release);
  stage.addEventListener("pointercancel", release);
  let settle = null;
  stage.addEventListener("wheel", (e) => {
    e.preventDefault();
    zoom(Math.exp(e.deltaY * 0.001));
    request(true);
    clearTimeout(settle);
    settle = setTimeout(() => request(false), 250);
  }, { passive: false });
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT" || !state.orbit) return;
    const step = Math.PI / 36, moves = {
      ArrowLeft: () => (e.shiftKey ? pan(-0.05, 0) : orbit(-step, 0)),
      ArrowRight: () => (e.shiftKey ? pan(0.05, 0) : orbit(step, 0)),
      ArrowUp: () => (e.shiftKey ? pan(0, -0.05) : orbit(0, step)),
      ArrowDown: () => (e.shiftKey ? pan(0, 0.05) : orbit(0, -step)),
      "+": () => zoom(0.9), "=": () => zoom(0.9), "-": () => zoom(1.1),
      r: () => { state.orbit = orbitOf(state.home); },
    };
    if (moves[e.key]) { e.preventDefault(); moves[e.key](); request(false); }
  });
  $("reset").addEventListener("click", () => { state.orbit = orbitOf(state.home); request(false); });
  $("compare").addEventListener("change", () => {
    $("variant-b").hidden = $("compare").value === "off";
    request(false);
  });
  $("save-png").addEventListener("click", () => save("png"));
  $("save-exr").addEventListener("click", () => save("exr"));
  $("copy-camera").addEventListener("click", async () => {
    const text = $("camera-toml").textContent;
    try { await navigator.clipboard.writeText(text); } catch (err) { /* shown anyway */ }
  });
}

async function save(kind) {
  const response = await fetch(`/save?format=${kind}`, {
    method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify(currentRequest(false)) });
  if (!response.ok) { showError((await response.json()).error); return; }
  const link = document.createElement("a");
  link.href = URL.createObjectURL(await response.blob());
  link.download = `view.${kind}`;
  document.body.append(link);
  link.click();
  link.remove();
}

// While an error shows (a broken scene file), ask again every two seconds: the page
// recovers by itself once the file is fixed.
setInterval(() => {
  if ($("error").hidden || !socket || socket.readyState !== WebSocket.OPEN) return;
  if (state.setup) request(false); else socket.send(JSON.stringify({ type: "setup" }));
}, 2000);

bindInput();
connect();
