// The player both pages share: a three.js scene that plays several skeleton clips in sync
// (side by side or overlaid), with play/pause, a frame scrubber, speed, loop, a timeline with
// each clip's key frames marked, per-clip labels and a per-frame error curve.
//
// A clip is {label, color, parents, fps, frames, joints, positions: Float32Array (frames*joints*3,
// metres, Y up), keys: [frame...], error: Float32Array(frames) | null}.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { DRACOLoader } from "three/addons/loaders/DRACOLoader.js";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import * as SkeletonUtils from "three/addons/utils/SkeletonUtils.js";

const JOINT_RADIUS = 0.012; // of the character's height: a sphere at every joint, a bone 0.6 of it thick
const HEAD_ROOM = 0.08; // of the height: a skeleton's head joint sits below the top of the head

export function decodeBytes(b64) {
  return Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
}

export function decodeFloats(b64) {
  return b64 ? new Float32Array(decodeBytes(b64).buffer) : null;
}

// three.js's Draco decoder (from npm, copied beside the bundle), given to the page as base64 when a
// mesh needs it: {js, wasm}. Blob URLs stand in for the files, so the page needs nothing from outside.
function dracoLoader(draco) {
  const url = (bytes, type) => URL.createObjectURL(new Blob([bytes], { type }));
  return new DRACOLoader().setDecoderPath({
    js: url(decodeBytes(draco.js), "text/javascript"),
    wasm: url(decodeBytes(draco.wasm), "application/wasm"),
  });
}

// A glTF file (bytes) parsed once; each clip that drives it gets a clone of its scene, with the
// three.js object of every glTF node, in the same order as the original's traversal.
export function loadMesh(bytes, draco = null) {
  const loader = new GLTFLoader();
  if (draco) loader.setDRACOLoader(dracoLoader(draco));
  return new Promise((resolve, reject) => loader.parse(bytes.buffer, "", (gltf) => {
    const nodes = [];
    gltf.scene.traverse((o) => nodes.push(gltf.parser.associations.get(o)?.nodes));
    resolve({ scene: gltf.scene, nodes, animations: gltf.animations });
  }, reject));
}

// The character's height: the largest extent of its joints at the first frame (standing: its height).
function heightOf(clip) {
  const p = clip.positions, box = new THREE.Box3(), v = new THREE.Vector3();
  for (let j = 0; j < clip.joints && p; j++) box.expandByPoint(v.set(p[j * 3], p[j * 3 + 1], p[j * 3 + 2]));
  const size = box.isEmpty() ? new THREE.Vector3(1, 1, 1) : box.getSize(v);
  return Math.max(size.x, size.y, size.z, 0.05);
}

const UP = new THREE.Vector3(0, 1, 0);

class SkeletonView {
  constructor(clip, scene) {
    this.clip = clip;
    this.height = heightOf(clip);
    const jointRadius = (this.jointRadius = JOINT_RADIUS * this.height);
    this.bones = clip.parents.map((p, j) => [p, j]).filter(([p]) => p >= 0);
    const color = new THREE.Color(clip.color);
    const material = new THREE.MeshLambertMaterial({ color }); // cheap to shade: software WebGL keeps up
    this.joints = new THREE.InstancedMesh(new THREE.SphereGeometry(jointRadius, 12, 8), material, clip.joints);
    const cylinder = new THREE.CylinderGeometry(jointRadius * 0.6, jointRadius * 0.6, 1, 8);
    cylinder.translate(0, 0.5, 0);
    this.limbs = new THREE.InstancedMesh(cylinder, material, Math.max(this.bones.length, 1));
    for (const mesh of [this.joints, this.limbs]) {
      mesh.castShadow = true;
      mesh.frustumCulled = false;
      scene.add(mesh);
    }
    this.offset = new THREE.Vector3();
    this.matrix = new THREE.Matrix4();
    this.a = new THREE.Vector3();
    this.b = new THREE.Vector3();
    this.q = new THREE.Quaternion();
  }

  // Drive a skinned mesh: each bone's world matrix is set from the clip's global rotation and
  // position, with the bone's world scale at rest (skinning then follows the bones).
  attachMesh(mesh, scene) {
    const copy = SkeletonUtils.clone(mesh.scene), byNode = new Map(), objects = [];
    copy.traverse((o) => objects.push(o));
    objects.forEach((o, i) => mesh.nodes[i] !== undefined && byNode.set(mesh.nodes[i], o));
    copy.traverse((o) => {
      if (o.isMesh) o.castShadow = true;
      // A skin whose clone lost a bone (BrainStem's shared joints): a bone at rest stands in, so that
      // three.js can still bound and cull the mesh.
      if (o.isSkinnedMesh) o.skeleton.bones = o.skeleton.bones.map((b) => b || new THREE.Bone());
    });
    scene.add(copy);
    copy.updateMatrixWorld(true);
    this.mesh = copy;
    this.meshBones = this.clip.nodes.map((n) => byNode.get(n) || null);
    this.restScale = this.meshBones.map((b) => (b ? new THREE.Vector3().setFromMatrixScale(b.matrixWorld) : null));
    for (const b of this.meshBones) if (b) b.matrixAutoUpdate = b.matrixWorldAutoUpdate = false;
    this.rotations = this.clip.rotations;
  }

  joint(frame, j, out) {
    const p = this.clip.positions, i = (frame * this.clip.joints + j) * 3;
    return out.set(p[i], p[i + 1], p[i + 2]).add(this.offset);
  }

  show(frame) {
    const f = Math.max(0, Math.min(this.clip.frames - 1, frame));
    const m = this.matrix, a = this.a, b = this.b;
    for (let j = 0; j < this.clip.joints; j++) {
      m.makeTranslation(this.joint(f, j, a));
      this.joints.setMatrixAt(j, m);
    }
    this.bones.forEach(([p, j], k) => {
      this.joint(f, p, a);
      this.joint(f, j, b);
      const length = b.distanceTo(a);
      this.q.setFromUnitVectors(UP, b.sub(a).normalize());
      m.compose(a, this.q, new THREE.Vector3(1, Math.max(length, 1e-6), 1));
      this.limbs.setMatrixAt(k, m);
    });
    this.joints.instanceMatrix.needsUpdate = true;
    this.limbs.instanceMatrix.needsUpdate = true;
    if (this.mesh) {
      const r = this.rotations, q = this.q;
      this.meshBones.forEach((bone, j) => {
        if (!bone) return;
        const i = (f * this.clip.joints + j) * 4;
        q.set(r[i + 1], r[i + 2], r[i + 3], r[i]); // stored w first
        bone.matrixWorld.compose(this.joint(f, j, a), q, this.restScale[j]);
      });
    }
  }

  // What the camera frames of this clip at a frame: its skinned mesh where it has one (posed, skinned),
  // else its joints from the body on, with room for the head above the head joint.
  extent(frame) {
    const box = new THREE.Box3(), p = new THREE.Vector3();
    this.show(frame);
    if (this.mesh) { // each vertex where its bones put it now
      this.mesh.updateMatrixWorld(true);
      box.expandByObject(this.mesh, true);
    }
    for (let j = this.bodyStart(); j < this.clip.joints; j++) box.expandByPoint(this.joint(Math.min(frame, this.clip.frames - 1), j, p));
    if (!this.mesh && !box.isEmpty()) box.max.y += HEAD_ROOM * this.height;
    return box.expandByScalar(this.jointRadius);
  }

  bounds() {
    const p = this.clip.positions, box = new THREE.Box3();
    for (let i = 0; i < p.length; i += 3) box.expandByPoint(this.a.set(p[i], p[i + 1], p[i + 2]));
    return box;
  }

  // The first joint of the body itself: past a chain of single-child joints above it (a placement root
  // left at the origin while the character walks away), which framing leaves out.
  bodyStart() {
    const children = new Array(this.clip.joints).fill(0);
    this.clip.parents.forEach((p) => p >= 0 && children[p]++);
    let j = 0;
    while (j < this.clip.joints - 1 && children[j] === 1 && this.clip.parents[j + 1] === j) j++;
    return j;
  }

  // How far any joint gets from the root across the ground, over the clip (every frame up to 500 of them):
  // the room the body itself needs, wherever its path takes it.
  reach() {
    const p = this.clip.positions, J = this.clip.joints, step = Math.max(1, Math.floor(this.clip.frames / 500));
    let r = 0;
    for (let f = 0; f < this.clip.frames; f += step) {
      const root = f * J * 3;
      for (let j = 1; j < J; j++) r = Math.max(r, Math.hypot(p[root + j * 3] - p[root], p[root + j * 3 + 2] - p[root + 2]));
    }
    return r;
  }

  dispose(scene) {
    if (this.mesh) scene.remove(this.mesh);
    for (const mesh of [this.joints, this.limbs]) {
      scene.remove(mesh);
      mesh.geometry.dispose();
    }
  }
}

export class Player {
  constructor(root) {
    this.root = root;
    this.canvas = root.querySelector("canvas.stage");
    this.renderer = new THREE.WebGLRenderer({ canvas: this.canvas, antialias: false, preserveDrawingBuffer: true });
    this.renderer.shadowMap.enabled = true;
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0xeef1f5);
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.01, 500);
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.addEventListener("change", () => (this.dirty = true));
    this.controls.addEventListener("start", () => (this.framed = null)); // the user's own view from then on
    this.framed = null; // the box the camera is fitted to (kept fitted on resize until the user moves it)
    this.dirty = true; // drawn only when something changed: an idle page costs nothing
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8899aa, 1.6));
    this.sun = new THREE.DirectionalLight(0xffffff, 2.0);
    this.sun.castShadow = true;
    this.sun.shadow.mapSize.set(1024, 1024);
    this.scene.add(this.sun, this.sun.target);
    this.ground = new THREE.Mesh(new THREE.PlaneGeometry(1, 1), new THREE.MeshLambertMaterial({ color: 0xd5d9df }));
    this.ground.rotation.x = -Math.PI / 2;
    this.ground.receiveShadow = true;
    this.scene.add(this.ground);
    this.grid = null;
    this.views = [];
    this.frame = 0;
    this.frames = 1;
    this.fps = 30;
    this.playing = false;
    this.layout = "side";
    this.ui = {
      play: root.querySelector(".play"), scrub: root.querySelector(".scrub"), speed: root.querySelector(".speed"),
      loop: root.querySelector(".loop"), label: root.querySelector(".frame-label"), layout: root.querySelector(".layout"),
      timeline: root.querySelector(".timeline"), legend: root.querySelector(".legend"), curve: root.querySelector("canvas.error-curve"),
    };
    this.ui.play.addEventListener("click", () => (this.playing ? this.pause() : this.play()));
    this.ui.scrub.addEventListener("input", () => this.setFrame(Number(this.ui.scrub.value)));
    this.ui.layout?.addEventListener("change", () => this.setLayout(this.ui.layout.value));
    this.ui.timeline.addEventListener("click", (e) => {
      if (e.target.closest(".key-marker")) return;
      const r = this.ui.timeline.getBoundingClientRect();
      this.setFrame(Math.round(((e.clientX - r.left) / r.width) * (this.frames - 1)));
    });
    this.measured = { frames: 0, since: 0, rate: 0 };
    this.last = null;
    // Dynamic resolution: while playing, the drawing scale drops when frames take longer than the
    // display allows (software WebGL, a weak GPU) and climbs back when there is time to spare.
    this.scale = 1;
    this.intervals = [];
    new ResizeObserver(() => this.resize()).observe(this.canvas);
    this.resize();
    this.renderer.setAnimationLoop((t) => this.tick(t));
  }

  setClips(clips, frameCamera = true, meshes = []) {
    for (const v of this.views) v.dispose(this.scene);
    this.views = clips.map((c) => new SkeletonView(c, this.scene));
    this.views.forEach((v) => v.clip.mesh !== undefined && meshes[v.clip.mesh] && v.attachMesh(meshes[v.clip.mesh], this.scene));
    this.frames = Math.max(1, ...clips.map((c) => c.frames));
    this.fps = clips[0]?.fps || 30;
    this.ui.scrub.max = String(this.frames - 1);
    this.frame = Math.min(this.frame, this.frames - 1);
    this.setLayout(this.layout, frameCamera);
    this.drawTimeline();
    this.drawLegend();
  }

  setLayout(layout, frameCamera = false) {
    this.layout = layout;
    const boxes = this.views.map((v) => v.bounds());
    // Side by side, each clip in a lane as wide as its body needs (not as wide as its path: variants of one
    // motion follow one path, so lanes that wide never collide, and the characters stay large in view).
    const width = Math.max(0.5, ...this.views.map((v) => 2 * v.reach())) * 1.15;
    this.views.forEach((v, i) => {
      const start = v.clip.frames ? v.clip.positions[0] : 0; // each lane starts where its clip's root starts
      v.offset.set(layout === "side" ? (i - (this.views.length - 1) / 2) * width - start : 0, 0, 0);
    });
    const all = new THREE.Box3();
    this.views.forEach((v, i) => all.union(boxes[i].clone().translate(v.offset)));
    if (all.isEmpty()) all.set(new THREE.Vector3(-1, 0, -1), new THREE.Vector3(1, 2, 1));
    const size = all.getSize(new THREE.Vector3()), centre = all.getCenter(new THREE.Vector3());
    const floor = all.min.y;
    const extent = Math.max(size.x, size.z, 2) * 1.6;
    this.ground.scale.set(extent, extent, 1);
    this.ground.position.set(centre.x, floor, centre.z);
    if (this.grid) this.scene.remove(this.grid);
    this.grid = new THREE.GridHelper(extent, Math.round(extent * 2), 0x9aa3ad, 0xc3c9d0);
    this.grid.position.set(centre.x, floor + 0.001, centre.z);
    this.scene.add(this.grid);
    this.sun.position.set(centre.x + extent, floor + extent * 1.5, centre.z + extent * 0.7);
    this.sun.target.position.copy(centre);
    const cam = this.sun.shadow.camera;
    cam.left = cam.bottom = -extent;
    cam.right = cam.top = extent;
    cam.far = extent * 6;
    cam.updateProjectionMatrix();
    if (frameCamera) { // on the characters where they stand now, not on everywhere they go
      const now = new THREE.Box3(), f = Math.floor(this.frame);
      for (const v of this.views) now.union(v.extent(f));
      if (now.isEmpty()) now.copy(all);
      this.framed = now;
      this.fitCamera();
    }
    this.show();
  }

  // The camera a little above the framed box, looking at its centre from the front, as close as lets
  // the whole box fill about 90% of the canvas's height or width, whichever binds first.
  fitCamera() {
    const box = this.framed;
    if (!box) return;
    const c = box.getCenter(new THREE.Vector3()), s = box.getSize(new THREE.Vector3());
    const half = Math.tan(THREE.MathUtils.degToRad(this.camera.fov) / 2), fill = 0.9;
    const tall = Math.max(s.y, 0.1) / 2 / (half * fill), wide = Math.max(s.x, 0.1) / 2 / (half * this.camera.aspect * fill);
    let distance = Math.max(tall, wide) + s.z / 2;
    const dir = new THREE.Vector3(0, 0.12, 1).normalize(); // from slightly above: the feet on the ground are seen
    const corners = [];
    for (const x of [box.min.x, box.max.x]) for (const y of [box.min.y, box.max.y]) for (const z of [box.min.z, box.max.z]) corners.push(new THREE.Vector3(x, y, z));
    for (let tries = 0; tries < 20; tries++) { // a deep box seen from above reaches past the edges: step back until every corner is in
      this.camera.position.copy(c).addScaledVector(dir, distance);
      this.camera.lookAt(c);
      this.camera.near = Math.max(0.01, distance / 100);
      this.camera.far = Math.max(500, distance * 20);
      this.camera.updateProjectionMatrix();
      this.camera.updateMatrixWorld(true);
      if (corners.every((k) => { const q = k.clone().project(this.camera); return Math.abs(q.x) <= 0.98 && Math.abs(q.y) <= 0.98; })) break;
      distance *= 1.08;
    }
    this.controls.target.copy(c);
    this.controls.update();
    this.dirty = true;
  }

  drawTimeline() {
    const tl = this.ui.timeline;
    tl.querySelectorAll(".key-marker").forEach((m) => m.remove());
    this.views.forEach((v, i) => {
      for (const k of v.clip.keys || []) {
        const m = document.createElement("div");
        m.className = "key-marker";
        m.dataset.clip = String(i);
        m.dataset.frame = String(k);
        m.style.left = `${(100 * k) / Math.max(1, this.frames - 1)}%`;
        m.style.top = `${4 + 6 * i}px`;
        m.style.background = v.clip.color;
        m.title = `${v.clip.label}: key ${k}`;
        tl.appendChild(m);
      }
    });
    this.drawCurve();
  }

  drawCurve() {
    const canvas = this.ui.curve;
    const withError = this.views.filter((v) => v.clip.error);
    canvas.style.display = withError.length ? "block" : "none";
    if (!withError.length) return;
    const w = (canvas.width = canvas.clientWidth * devicePixelRatio), h = (canvas.height = canvas.clientHeight * devicePixelRatio);
    const g = canvas.getContext("2d");
    g.clearRect(0, 0, w, h);
    const top = Math.max(1e-9, ...withError.map((v) => v.clip.error.reduce((a, b) => Math.max(a, b), 0)));
    for (const v of withError) {
      g.strokeStyle = v.clip.color;
      g.lineWidth = devicePixelRatio;
      g.beginPath();
      const e = v.clip.error, step = Math.max(1, Math.floor(e.length / w));
      for (let f = 0; f < e.length; f += step) {
        const x = (f / Math.max(1, this.frames - 1)) * w, y = h - (e[f] / top) * (h - 2) - 1;
        f ? g.lineTo(x, y) : g.moveTo(x, y);
      }
      g.stroke();
    }
    canvas.title = `per-frame joint position error (max ${(top * 100).toFixed(1)} cm)`;
  }

  drawLegend() {
    this.ui.legend.replaceChildren(...this.views.map((v) => {
      const item = document.createElement("span");
      item.className = "clip-label";
      item.innerHTML = `<i style="background:${v.clip.color}"></i>`;
      item.append(v.clip.label);
      return item;
    }));
  }

  play() {
    this.playing = true;
    this.ui.play.textContent = "Pause";
    this.measured = { frames: 0, since: performance.now(), rate: 0 };
  }

  pause() {
    this.playing = false;
    this.ui.play.textContent = "Play";
  }

  setFrame(f) {
    this.frame = Math.max(0, Math.min(this.frames - 1, f));
    this.show();
  }

  show() {
    const f = Math.floor(this.frame);
    for (const v of this.views) v.show(f);
    this.dirty = true;
    this.ui.scrub.value = String(f);
    this.ui.label.textContent = `${f} / ${this.frames - 1}`;
  }

  adapt(interval) {
    this.intervals.push(interval);
    if (this.intervals.length < 20) return;
    const mean = this.intervals.reduce((a, b) => a + b, 0) / this.intervals.length;
    this.intervals = [];
    const budget = 1000 / 60;
    const next = mean > budget * 1.15 ? this.scale * 0.8 : mean < budget * 1.05 ? this.scale * 1.1 : this.scale;
    const clamped = Math.max(0.3, Math.min(1, next));
    if (Math.abs(clamped - this.scale) > 1e-3) {
      this.scale = clamped;
      this.resize();
    }
  }

  tick(now) {
    if (this.playing && this.last !== null) this.adapt(now - this.last);
    if (this.playing && this.last !== null) {
      const speed = Number(this.ui.speed.value) || 1;
      let f = this.frame + ((now - this.last) / 1000) * this.fps * speed;
      if (f > this.frames - 1) {
        if (this.ui.loop.checked) f %= this.frames;
        else {
          f = this.frames - 1;
          this.pause();
        }
      }
      this.frame = f;
      this.show();
      this.measured.frames++;
      const elapsed = (now - this.measured.since) / 1000;
      if (elapsed > 0) this.measured.rate = this.measured.frames / elapsed;
    }
    this.last = now;
    if (this.dirty) {
      this.renderer.render(this.scene, this.camera);
      this.dirty = false;
    }
  }

  resize() {
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    if (!w || !h) return;
    this.renderer.setPixelRatio(devicePixelRatio * this.scale);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.fitCamera();
    this.dirty = true;
  }

  // For tests and scripts: where joint j of clip c is on the canvas now, in CSS pixels.
  screenPosition(c, j) {
    const p = this.views[c].joint(Math.floor(this.frame), j, new THREE.Vector3()).project(this.camera);
    return { x: ((p.x + 1) / 2) * this.canvas.clientWidth, y: ((1 - p.y) / 2) * this.canvas.clientHeight };
  }

  currentFrames() {
    return this.views.map((v) => Math.max(0, Math.min(v.clip.frames - 1, Math.floor(this.frame))));
  }
}

export function clipFromJson(c) {
  return { ...c, positions: decodeFloats(c.positions), error: decodeFloats(c.error), rotations: decodeFloats(c.rotations) };
}
