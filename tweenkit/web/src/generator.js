// The motion generator (`tweenkit serve`): open a clip, edit its keys and key poses, generate the
// in-betweens on the server, compare with the previous result, undo, download.
import * as THREE from "three";
import { TransformControls } from "three/addons/controls/TransformControls.js";
import { Player, clipFromJson, decodeFloats } from "./player.js";

const $ = (s) => document.querySelector(s);
const player = new Player($(".player"));
const Z_UP = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), -Math.PI / 2); // Z up -> Y up
const state = { session: null, rot: null, pos: null, keys: [], edits: new Map(), results: [], history: [], source: null, selected: 0 };
const gizmo = new TransformControls(player.camera, player.canvas);
gizmo.setMode("rotate");
gizmo.setSpace("world");
player.scene.add(gizmo.getHelper());
const handle = new THREE.Object3D();
player.scene.add(handle);
gizmo.addEventListener("dragging-changed", (e) => {
  player.controls.enabled = !e.value;
  if (e.value) snapshot();
});
gizmo.addEventListener("objectChange", () => rotateSelected(handle.quaternion));
gizmo.addEventListener("change", () => (player.dirty = true));

function status(text) {
  document.querySelectorAll("aside .status")[0].textContent = text;
}

function snapshot() {
  state.history.push({ keys: [...state.keys], edits: new Map([...state.edits].map(([f, q]) => [f, q.slice()])), results: state.results.length });
}

function localRotation(frame, j) {
  const edit = state.edits.get(frame);
  const r = edit ? edit : state.rot, i = edit ? j * 4 : (frame * state.session.joints.length + j) * 4;
  return new THREE.Quaternion(r[i + 1], r[i + 2], r[i + 3], r[i]); // stored w first
}

// Forward kinematics of one frame in the page's space (metres, Y up): global rotations and positions.
function pose(frame) {
  const J = state.session.joints.length, parents = state.session.parents, root = state.session.z_up ? Z_UP : new THREE.Quaternion();
  const g = [], p = [];
  for (let j = 0; j < J; j++) {
    const i = (frame * J + j) * 3, local = new THREE.Vector3(state.pos[i], state.pos[i + 1], state.pos[i + 2]).multiplyScalar(0.01);
    const par = parents[j];
    const pg = par >= 0 ? g[par] : root;
    g.push(pg.clone().multiply(localRotation(frame, j)));
    p.push(par >= 0 ? local.applyQuaternion(pg).add(p[par]) : local.applyQuaternion(root));
  }
  return { g, p };
}

function sourceClip() {
  const J = state.session.joints.length, T = state.session.frames, out = new Float32Array(T * J * 3);
  for (let f = 0; f < T; f++) {
    const { p } = pose(f);
    p.forEach((v, j) => out.set([v.x, v.y, v.z], (f * J + j) * 3));
  }
  return { label: `${state.session.name} (keys, edits)`, color: "#4a5563", parents: state.session.parents, fps: state.session.fps,
    frames: T, joints: J, positions: out, keys: state.keys, error: null };
}

function refreshFrame(frame) {
  const J = state.session.joints.length, { p } = pose(frame);
  p.forEach((v, j) => state.source.positions.set([v.x, v.y, v.z], (frame * J + j) * 3));
  player.show();
  placeHandle();
}

function show(frameCamera = false) {
  state.source.keys = state.keys;
  const shown = [state.source, ...state.results.slice(-2).reverse().map((r, i) => ({ ...r.clip, color: i ? "#b0b6bf" : "#2f7bd9" }))];
  player.setClips(shown, frameCamera || shown.length !== player.views.length); // re-framed when a clip comes or goes
  player.setFrame(player.frame);
  hookMarkers();
  const last = state.results[state.results.length - 1];
  const link = $(".download");
  const reportLink = $(".download-report");
  link.hidden = reportLink.hidden = !last;
  if (last) {
    link.href = `/api/sessions/${state.session.id}/results/${last.index}`;
    link.download = "";
    if (reportLink.href) URL.revokeObjectURL(reportLink.href);
    reportLink.href = URL.createObjectURL(new Blob([JSON.stringify(last.report, null, 2)], { type: "application/json" }));
    reportLink.download = `${state.session.name.replace(/\.[^.]*$/, "")}_tweened.report.json`;
  }
}

function currentFrame() {
  return Math.floor(player.frame);
}

function placeHandle() {
  if (!gizmo.object) return;
  const f = currentFrame(), { g, p } = pose(f);
  handle.position.copy(p[state.selected]).add(player.views[0].offset);
  handle.quaternion.copy(g[state.selected]);
  player.dirty = true;
}

function ensureKey(frame) {
  if (!state.keys.includes(frame)) {
    state.keys = [...state.keys, frame].sort((a, b) => a - b);
    show();
  }
}

function editPose(frame) {
  if (!state.edits.has(frame)) {
    const J = state.session.joints.length, q = new Float32Array(J * 4);
    for (let j = 0; j < J; j++) {
      const r = localRotation(frame, j);
      q.set([r.w, r.x, r.y, r.z], j * 4);
    }
    state.edits.set(frame, q);
  }
  return state.edits.get(frame);
}

function rotateSelected(globalRotation) {
  const f = currentFrame(), j = state.selected, par = state.session.parents[j];
  ensureKey(f);
  const { g } = pose(f);
  const parent = par >= 0 ? g[par] : state.session.z_up ? Z_UP : new THREE.Quaternion();
  const local = parent.clone().invert().multiply(globalRotation).normalize();
  editPose(f).set([local.w, local.x, local.y, local.z], j * 4);
  refreshFrame(f);
}

function hookMarkers() {
  document.querySelectorAll('.key-marker[data-clip="0"]').forEach((m) => {
    m.style.height = "10px";
    m.style.cursor = "ew-resize";
    m.onpointerdown = (e) => {
      e.preventDefault();
      const from = Number(m.dataset.frame), box = player.ui.timeline.getBoundingClientRect();
      const to = (ev) => Math.max(0, Math.min(state.session.frames - 1, Math.round(((ev.clientX - box.left) / box.width) * (state.session.frames - 1))));
      const move = (ev) => (m.style.left = `${(100 * to(ev)) / (state.session.frames - 1)}%`);
      const up = (ev) => {
        window.removeEventListener("pointermove", move);
        window.removeEventListener("pointerup", up);
        moveKey(from, to(ev));
      };
      window.addEventListener("pointermove", move);
      window.addEventListener("pointerup", up);
    };
  });
}

function moveKey(from, to) {
  if (from === to || state.keys.includes(to)) return show();
  snapshot();
  const carried = editPose(from).slice(); // the key takes its pose along
  state.edits.delete(from);
  state.keys = state.keys.filter((k) => k !== from).concat(to).sort((a, b) => a - b);
  state.edits.set(to, carried);
  refreshFrame(to);
  refreshFrame(from);
  player.setFrame(to);
  show();
}

async function request(url, options) {
  const res = await fetch(url, options);
  const body = await res.json();
  if (!res.ok) throw new Error(body.error || res.statusText);
  return body;
}

async function busy(work) {
  $(".busy").hidden = false;
  document.querySelectorAll("aside button").forEach((b) => (b.disabled = true));
  try {
    await work();
  } catch (e) {
    status(`error: ${e.message}`);
  } finally {
    $(".busy").hidden = true;
    document.querySelectorAll("aside button").forEach((b) => (b.disabled = false));
  }
}

let opening = 0; // the newest open wins: a clip the user picks is not replaced by the first one the page opened itself

async function openClip(field, value) {
  const mine = ++opening;
  const form = new FormData();
  form.append(field, value);
  form.append("every", $(".every").value);
  const s = await request("/api/sessions", { method: "POST", body: form });
  if (mine !== opening) return;
  Object.assign(state, { session: s, rot: decodeFloats(s.rotations), pos: decodeFloats(s.positions), keys: s.keys, edits: new Map(), results: [], history: [] });
  $(".joint").replaceChildren(...s.joints.map((n, j) => new Option(n, String(j))));
  state.selected = 0;
  state.source = sourceClip();
  show(true);
  status(`${s.name}: ${s.frames} frames at ${s.fps.toFixed(3)} fps, ${s.joints.length} joints, ${s.keys.length} keys`);
}

$(".file").addEventListener("change", () => busy(() => openClip("file", $(".file").files[0])));
$(".root-file").addEventListener("change", () => $(".root-file").value && busy(() => openClip("path", $(".root-file").value)));
// Something to edit at once: the first clip under --root, else the bundled example.
request("/api/files").then(({ files }) => {
  $(".root-files").hidden = !files.length;
  $(".root-file").append(...files.map((f) => new Option(f, f)));
  if (opening) return;
  if (files.length) $(".root-file").value = files[0];
  busy(() => (files.length ? openClip("path", files[0]) : openClip("example", "true")));
});

$(".joint").addEventListener("change", () => {
  state.selected = Number($(".joint").value);
  placeHandle();
});

$(".gizmo").addEventListener("click", () => {
  if (!state.session) return;
  if (gizmo.object) gizmo.detach();
  else {
    gizmo.attach(handle);
    placeHandle();
  }
  player.dirty = true;
});

player.ui.scrub.addEventListener("input", placeHandle);

$(".add-key").addEventListener("click", () => {
  if (!state.session || state.keys.includes(currentFrame())) return;
  snapshot();
  ensureKey(currentFrame());
});

$(".remove-key").addEventListener("click", () => {
  const f = currentFrame();
  if (!state.session || !state.keys.includes(f)) return status(`frame ${f} is not a key`);
  snapshot();
  state.keys = state.keys.filter((k) => k !== f);
  state.edits.delete(f);
  refreshFrame(f);
  show();
});

$(".copy").addEventListener("click", () => {
  if (!state.session) return;
  const f = currentFrame(), from = Math.max(0, Math.min(state.session.frames - 1, Number($(".copy-from").value)));
  snapshot();
  ensureKey(f);
  const J = state.session.joints.length, q = new Float32Array(J * 4);
  for (let j = 0; j < J; j++) {
    const r = localRotation(from, j);
    q.set([r.w, r.x, r.y, r.z], j * 4);
  }
  state.edits.set(f, q);
  refreshFrame(f);
});

$(".generate").addEventListener("click", () => busy(async () => {
  if (!state.session) return;
  snapshot();
  const poses = Object.fromEntries([...state.edits].filter(([f]) => state.keys.includes(f)).map(([f, q]) => [f, Array.from({ length: q.length / 4 }, (_, j) => Array.from(q.slice(j * 4, j * 4 + 4)))]));
  const body = { keys: state.keys, method: $(".method").value, smooth: Number($(".smooth").value) || 0,
                 foot_lock: $(".foot-lock").checked, poses };
  const r = await request(`/api/sessions/${state.session.id}/generate`, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  state.results.push({ index: r.result, clip: clipFromJson(r.clip), report: r.report });
  show();
  const c = r.report.checks || {};
  $(".report").textContent = `${r.report.method}: ${r.report.frames_generated} frames generated in ${r.report.seconds} s\n` +
    Object.entries(c).map(([k, v]) => `${k}: ${typeof v === "number" ? v.toPrecision(4) : v}`).join("\n") +
    (r.report.notes ? `\n${r.report.notes.join("\n")}` : "");
  status(`result ${r.result + 1} beside the previous one`);
}));

$(".undo").addEventListener("click", () => {
  const last = state.history.pop();
  if (!last) return status("nothing to undo");
  state.keys = last.keys;
  state.edits = last.edits;
  state.results = state.results.slice(0, last.results);
  state.source = sourceClip();
  show();
  placeHandle();
});

// For tests and scripts: turn the gizmo's handle by ``degrees`` about a world axis, as a drag on its ring does.
function turnHandle(x, y, z, degrees) {
  snapshot();
  handle.quaternion.premultiply(new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(x, y, z).normalize(), (degrees * Math.PI) / 180));
  gizmo.dispatchEvent({ type: "objectChange" });
}

window.tweenkit = { player, state, turnHandle };
