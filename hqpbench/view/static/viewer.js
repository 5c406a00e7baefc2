// hqpbench viewer: draws runs from the data the page carries (no server, no network).
// Poses arrive as int16 codes, differenced along time and deflated (see hqpbench/view/payload.py).
"use strict";
// Numbers as people read them: 6 significant digits at most, no binary noise (7.140000000000001)
// and no "-0" (a tick or value that is zero up to round-off).
function shortNumber(v) {
  if (v == null || !Number.isFinite(v)) return v == null ? "" : String(v);
  const r = Number(v.toPrecision(6));
  return String(Object.is(r, -0) || Math.abs(r) < 1e-300 ? 0 : r);
}


const GROUP_COLOURS = { body: 0x8b93a6, head: 0xb0a27a, arm: 0x5f87c6, right_arm: 0x5f87c6, left_arm: 0x7d6fc2,
  leg: 0x5aa27c, right_leg: 0x5aa27c, left_leg: 0x6fb39a, hand: 0xd08a4a, foot: 0x6f7f8f };
const FALLBACK_COLOURS = [0x5f87c6, 0x5aa27c, 0xd08a4a, 0x9a6fc2, 0xc2606f, 0x6fb3b3, 0xb0a27a, 0x8b93a6];
const PLOT_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
  "#7f7f7f", "#bcbd22"];
const RUN_DASH = [[], [6, 4], [2, 3], [8, 3, 2, 3]];
const Z_UP = new THREE.Vector3(0, 0, 1);

async function inflate(b64) {
  const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

async function unpack(p) {
  const bytes = await inflate(p.data);
  const a = p.dtype === "int16" ? new Int16Array(bytes.buffer)
    : p.dtype === "float64" ? new Float64Array(bytes.buffer) : new Float32Array(bytes.buffer);
  if (p.delta) {  // cumulative sum along time, wrapping like numpy's int16 sum
    const row = p.shape.slice(1).reduce((x, y) => x * y, 1);
    for (let i = row; i < a.length; i++) a[i] = a[i] + a[i - row];
  }
  return a;
}

function groupColour(group, i) {
  if (group in GROUP_COLOURS) return GROUP_COLOURS[group];
  return FALLBACK_COLOURS[i % FALLBACK_COLOURS.length];
}

// a capsule, cylinder or mesh of PyBullet's convention (axis along z) in three.js (y up by default)
function geometryOf(shape) {
  let g = null;
  const r = shape.radius || 0, len = shape.length || 0;
  if (shape.type === "capsule") g = new THREE.CapsuleGeometry(r, len, 6, 14);
  else if (shape.type === "cylinder") g = new THREE.CylinderGeometry(r, r, len, 20);
  else if (shape.type === "sphere") return new THREE.SphereGeometry(r, 20, 14);
  else if (shape.type === "box") {
    const h = shape.half_extents || [0.05, 0.05, 0.05];
    return new THREE.BoxGeometry(2 * h[0], 2 * h[1], 2 * h[2]);
  } else if (shape.type === "plane") return new THREE.PlaneGeometry(4, 4);
  if (g) { g.rotateX(Math.PI / 2); return g; }
  return null;
}

async function meshGeometry(mesh) {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(await unpack(mesh.positions), 3));
  g.setIndex(Array.from(await unpack(mesh.index)));
  g.computeVertexNormals();
  return g;
}

class RunView {
  constructor(run) { this.run = run; }

  async load() {
    const run = this.run;
    this.t = await unpack(run.t);
    this.shapes = await unpack(run.shapes);
    this.frames = await unpack(run.frames);
    this.pairs = run.pairs ? await unpack(run.pairs.data) : null;
    this.nShapes = run.shape_names.length;
    this.nFrames = run.frame_names.length;
    this.nPairs = run.pairs ? run.pairs.names.length : 0;
    for (const plot of run.plots) {
      plot.t = await unpack(plot.series.t);
      plot.values = [];
      for (const c of plot.series.columns) plot.values.push(await unpack(c.values));
    }
    this.build();
  }

  position(codes, at) {
    const g = this.run.grid;
    return new THREE.Vector3(g.offset + g.scale * codes[at], g.offset + g.scale * codes[at + 1],
      g.offset + g.scale * codes[at + 2]);
  }

  build() {
    const scene = this.scene = new THREE.Scene();
    scene.background = new THREE.Color(0xf4f5f7);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x8d8d8d, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(2, -1.5, 4);
    scene.add(sun);
    const grid = new THREE.GridHelper(4, 20, 0xb8bcc6, 0xd8dbe2);
    grid.rotateX(Math.PI / 2);
    scene.add(grid);
    const sc = this.run.scene;
    const groups = [...new Set(sc.shapes.map((s) => s.group))];
    this.shapeMeshes = [];
    this.meshPromises = [];
    sc.shapes.forEach((shape, i) => {
      const colour = groupColour(shape.group, groups.indexOf(shape.group));
      const mat = new THREE.MeshStandardMaterial({ color: colour, roughness: 0.6, metalness: 0.05 });
      let geo = geometryOf(shape);
      const mesh = new THREE.Mesh(geo || new THREE.BufferGeometry(), mat);
      if (shape.type === "mesh" && shape.mesh) {
        this.meshPromises.push(meshGeometry(shape.mesh).then((g) => { mesh.geometry = g; }));
      }
      mesh.userData = { kind: "shape", name: shape.name, link: shape.link, colour };
      scene.add(mesh);
      this.shapeMeshes.push(mesh);
    });
    for (const o of sc.obstacles) {
      const geo = geometryOf({ type: o.shape, radius: o.radius, length: o.length, half_extents: o.half_extents });
      if (!geo) continue;
      const m = new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color: 0x6b4f3a, roughness: 0.8 }));
      m.position.fromArray(o.position);
      m.quaternion.fromArray(o.quaternion);
      m.userData = { kind: "obstacle", name: o.name };
      scene.add(m);
    }
    for (const target of sc.targets) {
      const m = new THREE.Mesh(new THREE.SphereGeometry(0.025, 16, 12),
        new THREE.MeshStandardMaterial({ color: 0x1fa64a, transparent: true, opacity: 0.8 }));
      m.position.fromArray(target.position);
      m.userData = { kind: "target", name: `${target.task} target (${target.frame})` };
      scene.add(m);
      const ring = new THREE.Mesh(new THREE.TorusGeometry(0.045, 0.004, 8, 32),
        new THREE.MeshBasicMaterial({ color: 0x1fa64a }));
      ring.position.fromArray(target.position);
      ring.userData = { billboard: true };
      scene.add(ring);
      (this.rings = this.rings || []).push(ring);
    }
    // markers a plugin's task type put in scene.json: planes (n . p = offset) and points
    this.markerMeshes = (sc.markers || []).map((mk) => {
      let m = null;
      if (mk.kind === "plane" && mk.normal && typeof mk.offset === "number") {
        const n = new THREE.Vector3().fromArray(mk.normal);
        const len = n.length();
        if (!(len > 0)) return null;
        n.divideScalar(len);
        m = new THREE.Mesh(new THREE.PlaneGeometry(0.8, 0.8), new THREE.MeshBasicMaterial({ color: 0x8e44ad,
          transparent: true, opacity: 0.18, side: THREE.DoubleSide, depthWrite: false }));
        m.quaternion.setFromUnitVectors(new THREE.Vector3(0, 0, 1), n);
        m.position.copy(n.clone().multiplyScalar(mk.offset / len));  // the plane's point nearest the origin
      } else if (mk.kind === "point" && mk.position) {
        m = new THREE.Mesh(new THREE.SphereGeometry(0.02, 12, 8), new THREE.MeshBasicMaterial({ color: 0x8e44ad }));
        m.position.fromArray(mk.position);
      }
      if (!m) return null;
      m.userData = { kind: "marker", name: `${mk.task} (${mk.kind})` };
      scene.add(m);
      return m;
    }).filter((m) => m);
    // gaze: the camera's optical axis, and its target
    this.gazeLines = sc.gaze.map((gz) => {
      const geom = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]);
      const line = new THREE.Line(geom, new THREE.LineBasicMaterial({ color: 0xc0392b }));
      const tm = new THREE.Mesh(new THREE.OctahedronGeometry(0.03), new THREE.MeshBasicMaterial({ color: 0xc0392b }));
      tm.position.fromArray(gz.target);
      tm.userData = { kind: "target", name: `${gz.task} target` };
      scene.add(line, tm);
      return { gz, line, frame: this.run.frame_names.indexOf(gz.camera) };
    });
    // vision fields: a translucent cylinder along the camera axis
    this.fields = sc.vision_fields.map((f) => {
      const len = Math.min(f.length, 3.0);
      const geo = new THREE.CylinderGeometry(f.radius, f.radius, len, 32, 1, true);
      geo.translate(0, len / 2, 0);
      const mesh = new THREE.Mesh(geo, new THREE.MeshBasicMaterial({ color: 0xe6a00f, transparent: true,
        opacity: 0.18, side: THREE.DoubleSide, depthWrite: false }));
      mesh.userData = { kind: "field", name: `${f.task} (radius ${f.radius} m)` };
      scene.add(mesh);
      return { f, mesh, len, frame: this.run.frame_names.indexOf(f.camera) };
    });
    if (this.nPairs) {
      const geo = new THREE.BufferGeometry();
      geo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(this.nPairs * 6), 3));
      geo.setAttribute("color", new THREE.BufferAttribute(new Float32Array(this.nPairs * 6), 3));
      this.pairLines = new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ vertexColors: true }));
      this.pairLines.userData = { kind: "pairs" };
      this.pairLines.frustumCulled = false;
      scene.add(this.pairLines);
      this.dMin = this.run.scene.pairs.map((p) => p.d_min);
    }
    this.box = new THREE.Box3();
    this.k = -1;
  }

  index(time) {  // the last recorded state at or before time
    const t = this.t;
    let lo = 0, hi = t.length - 1;
    if (time >= t[hi]) return hi;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (t[mid] <= time + 1e-9) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  frameAt(k, j) {
    const at = (k * this.nFrames + j) * 7;
    const f = this.frames;
    return { p: this.position(f, at),
      q: new THREE.Quaternion(f[at + 3] / 32767, f[at + 4] / 32767, f[at + 5] / 32767, f[at + 6] / 32767).normalize() };
  }

  pairAt(k, i) {
    const at = (k * this.nPairs + i) * 7;
    return { d: this.pairs[at] * this.run.pairs.distance_scale, a: this.position(this.pairs, at + 1),
      b: this.position(this.pairs, at + 4) };
  }

  place(time, showAll) {
    const k = this.index(time);
    this.k = k;
    const s = this.shapes;
    this.shapeMeshes.forEach((mesh, i) => {
      const at = (k * this.nShapes + i) * 7;
      mesh.position.copy(this.position(s, at));
      mesh.quaternion.set(s[at + 3] / 32767, s[at + 4] / 32767, s[at + 5] / 32767, s[at + 6] / 32767).normalize();
    });
    for (const g of this.gazeLines) {
      if (g.frame < 0) continue;
      const { p, q } = this.frameAt(k, g.frame);
      const axis = new THREE.Vector3().fromArray(g.gz.axis).applyQuaternion(q);
      const pos = g.line.geometry.attributes.position;
      pos.setXYZ(0, p.x, p.y, p.z);
      const end = p.clone().addScaledVector(axis, g.gz.axis_length || 1.0);
      pos.setXYZ(1, end.x, end.y, end.z);
      pos.needsUpdate = true;
    }
    for (const f of this.fields) {
      if (f.frame < 0) continue;
      const { p, q } = this.frameAt(k, f.frame);
      const axis = new THREE.Vector3().fromArray(f.f.axis).applyQuaternion(q);
      f.mesh.position.copy(p);
      f.mesh.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), axis.normalize());
      // drawn up to just past the farthest target along the axis, as in the snapshots
      const targets = this.run.scene.targets.map((t) => new THREE.Vector3().fromArray(t.position).sub(p).dot(axis));
      const reach = targets.length ? Math.max(...targets) + 0.15 : f.len;
      f.mesh.scale.set(1, Math.max(0.05, Math.min(f.len, reach)) / f.len, 1);
    }
    if (this.nPairs) {
      const pos = this.pairLines.geometry.attributes.position, col = this.pairLines.geometry.attributes.color;
      for (let i = 0; i < this.nPairs; i++) {
        const { d, a, b } = this.pairAt(k, i);
        const room = d - this.dMin[i];
        const visible = showAll || room < 0.1;
        const c = room <= 1e-3 ? [0.85, 0.1, 0.1] : room < 0.05 ? [0.95, 0.55, 0.05] : [0.45, 0.45, 0.5];
        pos.setXYZ(2 * i, a.x, a.y, a.z);
        pos.setXYZ(2 * i + 1, visible ? b.x : a.x, visible ? b.y : a.y, visible ? b.z : a.z);
        col.setXYZ(2 * i, ...c);
        col.setXYZ(2 * i + 1, ...c);
      }
      pos.needsUpdate = true;
      col.needsUpdate = true;
    }
  }

  bounds() {
    this.place(0, false);
    const box = new THREE.Box3();
    for (const m of this.shapeMeshes) box.expandByObject(m);
    for (const t of this.run.scene.targets) box.expandByPoint(new THREE.Vector3().fromArray(t.position));
    return box;
  }

  // what the mouse is over: a collision pair's segment, a shape, an obstacle, a target
  describe(object, index) {
    const u = object.userData;
    if (u.kind === "pairs") {
      const i = Math.floor(index / 2);
      const { d } = this.pairAt(this.k, i);
      const p = this.run.scene.pairs[i];
      return `${p.a} \u2194 ${p.b}<br>d = ${(1000 * d).toFixed(2)} mm (d_min ${(1000 * p.d_min).toFixed(1)} mm)`;
    }
    if (u.kind === "shape" && this.nPairs) {
      let best = null;
      this.run.scene.pairs.forEach((p, i) => {
        if (p.a !== u.link && p.b !== u.link) return;
        const { d } = this.pairAt(this.k, i);
        if (best === null || d < best.d) best = { d, p };
      });
      if (best) {
        const other = best.p.a === u.link ? best.p.b : best.p.a;
        return `${u.link}<br>closest pair: ${other}, d = ${(1000 * best.d).toFixed(2)} mm`;
      }
      return u.link;
    }
    return u.kind === "shape" ? u.link : u.name;
  }
}

class Viewer {
  constructor(data) {
    this.data = data;
    this.time = 0;
    this.playing = false;
    this.speed = 1;
    this.showAll = false;
  }

  async start() {
    this.views = [];
    for (const run of this.data.runs) {
      const v = new RunView(run);
      await v.load();
      this.views.push(v);
    }
    await Promise.all(this.views.flatMap((v) => v.meshPromises));
    this.duration = Math.max(...this.views.map((v) => v.t[v.t.length - 1] || 0));
    this.dt = Math.min(...this.data.runs.map((r) => r.dt));
    this.setupRenderer();
    this.setupControls();
    this.setupPlots();
    this.setTime(0);
    document.body.dataset.ready = "1";
    requestAnimationFrame((ts) => this.tick(ts));
  }

  setupRenderer() {
    const holder = document.getElementById("stage");
    this.canvas = document.createElement("canvas");
    this.canvas.id = "scene";
    holder.appendChild(this.canvas);
    try {
      this.renderer = new THREE.WebGLRenderer({ canvas: this.canvas, antialias: true, preserveDrawingBuffer: true });
    } catch (err) {
      // no WebGL (a browser started with --disable-gpu and no software fallback, a remote session):
      // say so where the 3D view would be, and keep the plots, the scrubber and the table working
      this.renderer = null;
      this.canvas.remove();
      const note = `3D view unavailable: this browser gives the page no WebGL (${String(err.message || err)}). ` +
        "The plots below work; enable hardware acceleration or WebGL, or watch `hqpbench video` instead.";
      document.getElementById("error").textContent = note;
      holder.classList.add("no-webgl");
      holder.textContent = note;
      return;
    }
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setScissorTest(true);
    const box = new THREE.Box3();
    for (const v of this.views) box.union(v.bounds());
    const centre = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3()).length() || 1;
    this.camera = new THREE.PerspectiveCamera(36, 1, 0.02, 50);
    this.camera.up.copy(Z_UP);
    this.camera.position.copy(centre).add(new THREE.Vector3(1.0, -1.15, 0.55).multiplyScalar(1.05 * size));
    this.controls = new THREE.OrbitControls(this.camera, this.canvas);
    this.controls.target.copy(centre);
    this.controls.update();
    this.controls.addEventListener("change", () => { this.dirty = true; });
    this.labels = this.views.map((v) => {
      const el = document.createElement("div");
      el.className = "run-label";
      el.textContent = `${v.run.name} (${v.run.status})`;
      holder.appendChild(el);
      return el;
    });
    this.tooltip = document.getElementById("tooltip");
    this.raycaster = new THREE.Raycaster();
    this.raycaster.params.Line.threshold = 0.01;
    this.canvas.addEventListener("pointermove", (e) => this.hover(e));
    this.canvas.addEventListener("pointerleave", () => { this.tooltip.style.display = "none"; });
    new ResizeObserver(() => this.resize()).observe(holder);
    this.resize();
  }

  resize() {
    if (!this.renderer) return;
    const holder = document.getElementById("stage");
    const w = holder.clientWidth, h = holder.clientHeight;
    this.renderer.setSize(w, h, false);
    this.canvas.style.width = `${w}px`;
    this.canvas.style.height = `${h}px`;
    const n = this.views.length;
    this.camera.aspect = w / n / h;
    this.camera.updateProjectionMatrix();
    this.labels.forEach((el, i) => { el.style.left = `${(i * w) / n + 8}px`; });
    this.dirty = true;
  }

  hover(e) {
    const rect = this.canvas.getBoundingClientRect();
    const n = this.views.length, w = rect.width / n;
    const i = Math.min(n - 1, Math.floor((e.clientX - rect.left) / w));
    const x = ((e.clientX - rect.left - i * w) / w) * 2 - 1, y = -((e.clientY - rect.top) / rect.height) * 2 + 1;
    this.raycaster.setFromCamera(new THREE.Vector2(x, y), this.camera);
    const view = this.views[i];
    const hits = this.raycaster.intersectObjects(view.scene.children, false)
      .filter((h) => h.object.userData && h.object.userData.kind);
    // a pair's segment wins over the shape it touches: it is what the tooltip is for
    const hit = hits.find((h) => h.object.userData.kind === "pairs") || hits[0];
    if (!hit) { this.tooltip.style.display = "none"; return; }
    this.tooltip.innerHTML = view.describe(hit.object, hit.index);
    this.tooltip.style.display = "block";
    this.tooltip.style.left = `${e.clientX - rect.left + 14}px`;
    this.tooltip.style.top = `${e.clientY - rect.top + 10}px`;
  }

  setupControls() {
    const scrub = this.scrubber = document.getElementById("scrubber");
    scrub.max = this.duration;
    scrub.step = this.dt;
    scrub.addEventListener("input", () => { this.playing = false; this.updateButton(); this.setTime(+scrub.value); });
    this.playButton = document.getElementById("play");
    this.playButton.addEventListener("click", () => {
      if (!this.playing && this.time >= this.duration) this.time = 0;
      this.playing = !this.playing;
      this.last = null;
      this.updateButton();
    });
    document.getElementById("speed").addEventListener("change", (e) => { this.speed = +e.target.value; });
    document.getElementById("all-pairs").addEventListener("change", (e) => {
      this.showAll = e.target.checked;
      this.setTime(this.time);
    });
    document.addEventListener("keydown", (e) => {
      if (e.target.tagName === "INPUT" && e.target.type !== "range") return;
      if (e.code === "Space") { e.preventDefault(); this.playButton.click(); }
      if (e.code === "ArrowRight") this.setTime(Math.min(this.duration, this.time + this.dt));
      if (e.code === "ArrowLeft") this.setTime(Math.max(0, this.time - this.dt));
    });
  }

  updateButton() { this.playButton.textContent = this.playing ? "\u275a\u275a pause" : "\u25b6 play"; }

  setupPlots() {
    const holder = document.getElementById("plots");
    const width = () => Math.max(260, holder.clientWidth - 16);
    const titles = [...new Set(this.views.flatMap((v) => v.run.plots.map((p) => p.title)))];
    this.plots = titles.map((title) => {
      const tables = [], series = [{ value: (u, v) => shortNumber(v) }];
      let unit = "";
      this.views.forEach((v, r) => {
        const plot = v.run.plots.find((p) => p.title === title);
        if (!plot) return;
        unit = plot.unit;
        tables.push([Array.from(plot.t), ...plot.values.map((a) => Array.from(a, (x) => (Number.isFinite(x) ? x : null)))]);
        plot.series.columns.forEach((c, j) => {
          series.push({ label: this.views.length > 1 ? `${v.run.name}: ${c.label}` : c.label,
            stroke: PLOT_COLOURS[j % PLOT_COLOURS.length], dash: RUN_DASH[r % RUN_DASH.length], width: 1.4,
            spanGaps: false, points: { show: false }, value: (u, v) => shortNumber(v) });
        });
      });
      const data = tables.length === 1 ? tables[0] : uPlot.join(tables);
      const el = document.createElement("div");
      el.className = "plot";
      holder.appendChild(el);
      const u = new uPlot({ title: unit ? `${title} [${unit}]` : title, width: width(), height: 170, series,
        cursor: { drag: { x: false, y: false } }, legend: { live: false },
        scales: { x: { time: false } },
        axes: [{ label: "t [s]", size: 36, values: (u, ticks) => ticks.map(shortNumber) },
               { size: 56, values: (u, ticks) => ticks.map(shortNumber) }] }, data, el);
      const line = document.createElement("div");
      line.className = "time-cursor";
      u.over.appendChild(line);
      u.over.addEventListener("click", (e) => {
        const t = u.posToVal(e.offsetX, "x");
        this.playing = false; this.updateButton();
        this.setTime(Math.max(0, Math.min(this.duration, t)));
      });
      return { u, line };
    });
    new ResizeObserver(() => {
      for (const p of this.plots) p.u.setSize({ width: width(), height: 170 });
      this.moveCursors();
    }).observe(holder);
  }

  moveCursors() {
    for (const p of this.plots) {
      p.line.style.left = `${p.u.valToPos(this.time, "x")}px`;
    }
  }

  setTime(t) {
    this.time = t;
    for (const v of this.views) v.place(t, this.showAll);
    this.scrubber.value = t;
    document.getElementById("time").textContent = `t = ${t.toFixed(2)} s / ${this.duration.toFixed(2)} s`;
    this.moveCursors();
    this.dirty = true;
  }

  stop() {  // before another run is opened in the same page (the study table)
    this.stopped = true;
    this.renderer.dispose();
    for (const id of ["scrubber", "play", "speed", "all-pairs"]) {
      const el = document.getElementById(id);
      el.replaceWith(el.cloneNode(true));  // drops this viewer's listeners
    }
  }

  tick(ts) {
    if (this.stopped) return;
    if (this.playing) {
      if (this.last != null) {
        const t = this.time + ((ts - this.last) / 1000) * this.speed;
        if (t >= this.duration) { this.playing = false; this.updateButton(); }
        this.setTime(Math.min(t, this.duration));
      }
      this.last = ts;
    }
    if (this.dirty) this.render();
    requestAnimationFrame((x) => this.tick(x));
  }

  render() {
    if (!this.renderer) { this.dirty = false; return; }
    const size = this.renderer.getSize(new THREE.Vector2());
    const n = this.views.length, w = Math.floor(size.x / n);
    this.views.forEach((v, i) => {
      for (const ring of v.rings || []) ring.quaternion.copy(this.camera.quaternion);  // rings face the viewer
      this.renderer.setViewport(i * w, 0, w, size.y);
      this.renderer.setScissor(i * w, 0, w, size.y);
      this.renderer.render(v.scene, this.camera);
    });
    this.dirty = false;
  }
}

window.addEventListener("DOMContentLoaded", () => {
  const data = JSON.parse(document.getElementById("hqp-data").textContent);
  const show = (runs) => {
    const viewer = new Viewer({ runs });
    window.hqpView = viewer;
    return viewer.start();
  };
  if (data.study) {
    window.hqpStudy = new StudyTable(data, show);
  } else {
    show(data.runs).catch((err) => { document.getElementById("error").textContent = String(err); throw err; });
  }
});

// a sweep or tuning folder: its table; a click opens the row's run, shift-click adds it beside
class StudyTable {
  constructor(data, show) {
    this.data = data;
    this.show = show;
    this.open = [];
    const table = document.getElementById("study-table");
    const head = table.createTHead().insertRow();
    for (const c of data.study.columns) {
      const th = document.createElement("th");
      th.textContent = c;
      head.appendChild(th);
    }
    const body = table.createTBody();
    data.study.rows.forEach((row) => {
      const tr = body.insertRow();
      tr.dataset.id = row.id;
      if (!(row.id in data.study.runs)) tr.className = "no-run";
      for (const c of data.study.columns) tr.insertCell().textContent = row.cells[c] ?? "";
      tr.addEventListener("click", (e) => this.choose(row.id, e.shiftKey));
    });
    document.body.dataset.ready = "1";
  }

  choose(id, add) {
    const run = this.data.study.runs[id];
    if (!run) return;
    this.open = add ? [...this.open.filter((x) => x !== id), id] : [id];
    for (const tr of document.querySelectorAll("#study-table tbody tr")) {
      tr.classList.toggle("open", this.open.includes(tr.dataset.id));
    }
    document.getElementById("stage").innerHTML = "<div id=\"tooltip\"></div>";  // the tooltip lives in the stage
    document.getElementById("plots").innerHTML = "";
    document.getElementById("viewer").style.display = "";
    delete document.body.dataset.ready;
    const runs = this.open.map((x) => JSON.parse(JSON.stringify(this.data.study.runs[x])));
    if (this.viewer) this.viewer.stop();
    this.show(runs).then(() => { this.viewer = window.hqpView; });
  }
}
