// molmra viewer: the page that `molmra view` writes. It reads the embedded hierarchy,
// reconstructs the chosen level with the chosen per-level gains (reconstruct.js, the same
// arithmetic as the C++ synthesis) and shows it with three.js. window.molmraViewer is the
// programmatic interface that the UI's controls call too (and tests/viewer_test.mjs).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { COLORMAPS, colorScale, colormapColor } from './colormap.js';
import { embeddedHierarchy } from './load.js';
import { parseHierarchy } from './mra.js';
import { detailMagnitudes, filterMask, levelFaces, levelVertices, synthesize } from './reconstruct.js';

const $ = (id) => document.getElementById(id);
const NONE = '(none)';
const DETAIL = 'detail |d| of ';
const LABELS = ['atom_serial', 'residue_number', 'chain_index'];

const state = {
    h: null,
    level: 0,
    gains: null, // Float64Array, one per detail level
    color: NONE,
    colormap: 'auto',
    filterProperty: false,
    values: null, // synthesized values, numVertices x nc
    scale: null,
    scaleKey: '',
    picked: -1,
};
const timings = {};
let three = null;

function fmt(x) {
    if (!Number.isFinite(x)) return String(x);
    const a = Math.abs(x);
    return a !== 0 && (a >= 1e5 || a < 1e-3) ? x.toExponential(3) : String(+x.toPrecision(6));
}

function attribute(name) {
    const a = state.h.attributes.find((x) => x.name === name);
    if (!a) throw new Error(`no attribute '${name}' (available: ${state.h.attributes.map((x) => x.name).join(', ')})`);
    return a;
}

// --- reconstruction and the geometry buffers ---------------------------------------------

function mask() {
    const names = ['position'];
    if (state.filterProperty && state.color !== NONE && !state.color.startsWith(DETAIL)) names.push(state.color);
    return filterMask(state.h, names);
}

// Components of `state.values` that are current for the level, gains and mask (the
// synthesis computes only what is shown; other components when asked for).
const current = new Set();

function components(name) {
    const a = attribute(name);
    return Array.from({ length: a.width }, (_, c) => a.offset + c);
}

function ensure(comps) {
    const missing = comps.filter((c) => !current.has(c));
    if (!missing.length) return;
    const t0 = performance.now();
    state.values = synthesize(state.h, state.level, state.gains, mask(), state.values, missing);
    for (const c of missing) current.add(c);
    timings.reconstruct = performance.now() - t0;
}

function reconstruct() {
    current.clear();
    const comps = components('position');
    if (state.color !== NONE && !state.color.startsWith(DETAIL)) comps.push(...components(state.color));
    ensure(comps);
}

function updateGeometry(levelChanged) {
    const t0 = performance.now();
    const { h, values } = state;
    const nc = h.nc;
    const g = three.geometry;
    const pos = g.attributes.position.array;
    const nor = g.attributes.normal.array;
    const verts = levelVertices(h, state.level);
    for (let i = 0; i < verts.length; i++) {
        const v = verts[i];
        pos[3 * v] = values[v * nc];
        pos[3 * v + 1] = values[v * nc + 1];
        pos[3 * v + 2] = values[v * nc + 2];
    }
    const faces = levelFaces(h, state.level);
    if (levelChanged) {
        // one index buffer per level, kept: a new one per visit would leave GPU buffers behind
        if (!three.indices.has(state.level)) three.indices.set(state.level, new THREE.BufferAttribute(faces, 1));
        g.setIndex(three.indices.get(state.level));
    }
    // area-weighted vertex normals of M^k
    for (let i = 0; i < verts.length; i++) nor[3 * verts[i]] = nor[3 * verts[i] + 1] = nor[3 * verts[i] + 2] = 0;
    for (let f = 0; f < faces.length; f += 3) {
        const a = 3 * faces[f], b = 3 * faces[f + 1], c = 3 * faces[f + 2];
        const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
        const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
        const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
        nor[a] += nx;
        nor[a + 1] += ny;
        nor[a + 2] += nz;
        nor[b] += nx;
        nor[b + 1] += ny;
        nor[b + 2] += nz;
        nor[c] += nx;
        nor[c + 1] += ny;
        nor[c + 2] += nz;
    }
    for (let i = 0; i < verts.length; i++) {
        const p = 3 * verts[i];
        const l = Math.hypot(nor[p], nor[p + 1], nor[p + 2]) || 1;
        nor[p] /= l;
        nor[p + 1] /= l;
        nor[p + 2] /= l;
    }
    g.attributes.position.needsUpdate = true;
    g.attributes.normal.needsUpdate = true;
    g.computeBoundingSphere();
    timings.geometry = performance.now() - t0;
}

// Scalar per vertex of M^0 of the current colour choice (null: none).
function scalar() {
    const { h } = state;
    if (state.color === NONE) return null;
    if (state.color.startsWith(DETAIL)) {
        if (state.level >= h.levels.length) return null; // the base has no details
        return detailMagnitudes(h, state.level, attribute(state.color.slice(DETAIL.length)));
    }
    const a = attribute(state.color);
    ensure(components(state.color));
    const out = new Float64Array(h.numVertices);
    const verts = levelVertices(h, state.level);
    const values = state.values;
    for (let i = 0; i < verts.length; i++) out[verts[i]] = values[verts[i] * h.nc + a.offset];
    return out;
}

function updateColors() {
    const t0 = performance.now();
    const col = three.geometry.attributes.color.array;
    const verts = levelVertices(state.h, state.level);
    const s = scalar();
    if (!s) {
        for (let i = 0; i < verts.length; i++) col[3 * verts[i]] = col[3 * verts[i] + 1] = col[3 * verts[i] + 2] = 0.8;
        state.scale = null;
    } else {
        const key = [state.color, state.colormap, state.level, state.filterProperty ? Array.from(state.gains).join() : ''].join('|');
        if (key !== state.scaleKey || !state.scale) {
            const onLevel = new Float64Array(verts.length);
            for (let i = 0; i < verts.length; i++) onLevel[i] = s[verts[i]];
            const name = state.color.startsWith(DETAIL) ? 'detail' : state.color;
            state.scale = colorScale(name, onLevel, state.colormap);
            state.scaleKey = key;
        }
        const sc = state.scale;
        for (let i = 0; i < verts.length; i++) {
            const v = verts[i];
            if (!sc || Number.isNaN(s[v])) col[3 * v] = col[3 * v + 1] = col[3 * v + 2] = 0.5;
            else colormapColor(sc.map, (s[v] - sc.lo) / (sc.hi - sc.lo), col, 3 * v);
        }
    }
    three.geometry.attributes.color.needsUpdate = true;
    drawColorBar();
    timings.colors = performance.now() - t0;
}

// The colour bar: a CSS gradient through 33 samples of the map (no 2D canvas needed).
function drawColorBar() {
    const rgb = new Float64Array(3);
    const stops = [];
    for (let i = 0; i <= 32; i++) {
        if (state.scale) colormapColor(state.scale.map, i / 32, rgb, 0);
        else rgb.fill(0.8);
        stops.push(`rgb(${Array.from(rgb, (x) => Math.round(255 * x)).join(',')}) ${(100 * i) / 32}%`);
    }
    $('bar').style.background = `linear-gradient(to right, ${stops.join(', ')})`;
    $('barlo').textContent = state.scale ? fmt(state.scale.lo) : '';
    $('barhi').textContent = state.scale ? `${fmt(state.scale.hi)} (${state.scale.map})` : '';
}

function render() {
    three.renderer.render(three.scene, three.camera);
}

let pending = 0;
function requestRender() {
    if (!pending) pending = requestAnimationFrame(() => ((pending = 0), render()));
}

// Everything after a change; synchronous, so that values() is current when a setter returns.
function refresh({ levelChanged = false, gainsChanged = true } = {}) {
    const t0 = performance.now();
    if (gainsChanged || levelChanged) {
        reconstruct();
        updateGeometry(levelChanged);
    }
    updateColors();
    updateLevelInfo();
    showPick(false);
    render();
    timings.update = performance.now() - t0;
}

// --- UI -----------------------------------------------------------------------------------

function updateLevelInfo() {
    const { h, level } = state;
    const nv = levelVertices(h, level).length;
    const nf = levelFaces(h, level).length / 3;
    $('level').value = String(level);
    $('levelval').textContent = String(level);
    $('levelinfo').textContent = `${nv.toLocaleString('en')} vertices, ${nf.toLocaleString('en')} faces` + (level === h.levels.length ? ' (base)' : '');
    $('gainattr').textContent = state.filterProperty && state.color !== NONE && !state.color.startsWith(DETAIL) ? ` and ${state.color}` : '';
    for (let k = 0; k < h.levels.length; k++) $(`gain${k}`).parentElement.style.opacity = k < level ? 0.45 : 1;
}

// The sliders fire an input event per value they pass: the latest value of each control is
// applied once per frame. Every api method first applies what is pending (flushUi).
const pendingUi = new Map();
let uiFrame = 0;
function scheduleUi(key, fn) {
    pendingUi.set(key, fn);
    if (!uiFrame) uiFrame = requestAnimationFrame(flushUi);
}
function flushUi() {
    cancelAnimationFrame(uiFrame);
    uiFrame = 0;
    const fns = [...pendingUi.values()];
    pendingUi.clear();
    for (const fn of fns) fn();
}

function buildControls() {
    const { h } = state;
    const K = h.levels.length;
    const lv = $('level');
    lv.max = String(K);
    lv.addEventListener('input', () => scheduleUi('level', () => api.setLevel(Number(lv.value))));
    const box = $('gains');
    for (let k = 0; k < K; k++) {
        const row = document.createElement('div');
        row.className = 'row';
        row.innerHTML = `<span>d${k}</span><input id="gain${k}" type="range" min="0" max="2" step="0.01" value="1"><span id="gainval${k}" class="num">1.00</span>`;
        box.appendChild(row);
        const input = row.querySelector('input');
        input.addEventListener('input', () => scheduleUi(`gain${k}`, () => api.setGain(k, Number(input.value))));
    }
    $('resetgains').addEventListener('click', () => api.setGains(new Array(K).fill(1)));
    const sel = $('color');
    const names = [NONE];
    for (const a of h.attributes) if (a.width === 1) names.push(a.name);
    if (K > 0) for (const a of h.attributes) names.push(DETAIL + a.name);
    for (const n of names) sel.add(new Option(n, n));
    sel.addEventListener('change', () => api.setColor(sel.value));
    const cm = $('colormap');
    for (const n of Object.keys(COLORMAPS)) cm.add(new Option(n, n));
    cm.addEventListener('change', () => api.setColormap(cm.value));
    $('filterprop').addEventListener('change', () => api.setFilterProperty($('filterprop').checked));
}

function pickInfo(v) {
    ensure(Array.from({ length: state.h.nc }, (_, c) => c));
    const { h, values } = state;
    const lines = [`vertex ${v} (M^0 index)`];
    for (const a of h.attributes) {
        const x = [];
        for (let c = 0; c < a.width; c++) x.push(values[v * h.nc + a.offset + c]);
        const shown = LABELS.includes(a.name) ? x.map((y) => String(Math.round(y))) : x.map(fmt);
        lines.push(`${a.name}: ${shown.join(', ')}`);
    }
    const lab = {};
    for (const n of LABELS) {
        const a = h.attributes.find((x) => x.name === n);
        if (a) lab[n] = Math.round(values[v * h.nc + a.offset]);
    }
    if ('residue_number' in lab) {
        let r = `residue ${lab.residue_number}`;
        if ('chain_index' in lab) r += `, chain index ${lab.chain_index}`;
        if ('atom_serial' in lab) r += `, atom ${lab.atom_serial}`;
        lines.splice(1, 0, r);
    }
    if (state.level < h.levels.length) {
        const d = detailMagnitudes(h, state.level, h.attributes[0])[v];
        lines.push(`|d position| at level ${state.level}: ${fmt(d)}`);
    }
    return { vertex: v, residue: lab.residue_number ?? null, text: lines.join('\n') };
}

// Position of v in the increasing array `verts` (binary search), or of the first greater.
function rank(verts, v) {
    let lo = 0, hi = verts.length;
    while (lo < hi) {
        const mid = (lo + hi) >>> 1;
        if (verts[mid] < v) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

function hasVertex(verts, v) {
    const i = rank(verts, v);
    return i < verts.length && verts[i] === v;
}

// Updates the picked vertex's marker and panel. The panel needs every component: after a
// change of level or gains (full = false) it is brought up to date once the controls rest.
let pickTimer = 0;
function showPick(full = true) {
    clearTimeout(pickTimer);
    const v = state.picked;
    const inLevel = v >= 0 && hasVertex(levelVertices(state.h, state.level), v);
    three.marker.visible = inLevel;
    if (!inLevel) {
        $('pick').textContent = v >= 0 ? `vertex ${v} is not in M^${state.level}` : '';
        return;
    }
    const nc = state.h.nc;
    three.marker.position.set(state.values[v * nc], state.values[v * nc + 1], state.values[v * nc + 2]);
    if (full) $('pick').textContent = pickInfo(v).text;
    else pickTimer = setTimeout(() => ($('pick').textContent = pickInfo(v).text), 250);
}

function pickAt(clientX, clientY) {
    const el = three.renderer.domElement;
    const r = el.getBoundingClientRect();
    const p = new THREE.Vector2(((clientX - r.left) / r.width) * 2 - 1, -((clientY - r.top) / r.height) * 2 + 1);
    const ray = new THREE.Raycaster();
    ray.setFromCamera(p, three.camera);
    const hit = ray.intersectObject(three.mesh, false)[0];
    if (!hit) return -1;
    const pos = three.geometry.attributes.position;
    let best = -1, bestD = Infinity;
    for (const v of [hit.face.a, hit.face.b, hit.face.c]) {
        const d = hit.point.distanceToSquared(new THREE.Vector3().fromBufferAttribute(pos, v));
        if (d < bestD) (bestD = d), (best = v);
    }
    return best;
}

// --- scene --------------------------------------------------------------------------------

function setupScene() {
    const { h } = state;
    const host = $('view');
    const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setSize(host.clientWidth, host.clientHeight);
    renderer.setClearColor(0xffffff, 1);
    host.appendChild(renderer.domElement);
    const n = h.numVertices;
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * n), 3));
    geometry.setAttribute('normal', new THREE.BufferAttribute(new Float32Array(3 * n), 3));
    geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(3 * n), 3));
    const material = new THREE.MeshPhongMaterial({ vertexColors: true, side: THREE.DoubleSide, shininess: 25, specular: 0x222222 });
    const mesh = new THREE.Mesh(geometry, material);
    const scene = new THREE.Scene();
    scene.add(mesh);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 1.2));
    const camera = new THREE.PerspectiveCamera(35, host.clientWidth / host.clientHeight, 0.1, 1000);
    const head = new THREE.DirectionalLight(0xffffff, 1.6);
    head.position.set(0.3, 0.5, 1);
    camera.add(head);
    scene.add(camera);
    const marker = new THREE.Mesh(new THREE.SphereGeometry(1, 16, 12), new THREE.MeshBasicMaterial({ color: 0xff00ff }));
    marker.visible = false;
    scene.add(marker);
    const controls = new OrbitControls(camera, renderer.domElement);
    controls.addEventListener('change', requestRender);
    three = { renderer, geometry, mesh, scene, camera, controls, marker, indices: new Map() };

    // pick on a click that did not drag
    let down = null;
    renderer.domElement.addEventListener('pointerdown', (e) => (down = [e.clientX, e.clientY]));
    renderer.domElement.addEventListener('pointerup', (e) => {
        if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 4) {
            const t0 = performance.now();
            api.pickVertex(pickAt(e.clientX, e.clientY));
            timings.pick = performance.now() - t0;
        }
        down = null;
    });
    window.addEventListener('resize', () => {
        renderer.setSize(host.clientWidth, host.clientHeight);
        camera.aspect = host.clientWidth / host.clientHeight;
        camera.updateProjectionMatrix();
        render();
    });
}

function frameCamera() {
    const s = three.geometry.boundingSphere;
    const { camera, controls, marker } = three;
    const d = s.radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2));
    camera.near = d / 100;
    camera.far = d * 10;
    camera.position.copy(s.center).add(new THREE.Vector3(0, 0, d * 1.05));
    camera.updateProjectionMatrix();
    controls.target.copy(s.center);
    controls.update();
    marker.scale.setScalar(s.radius / 80);
}

// --- the programmatic interface --------------------------------------------------------------

const api = {
    /** Resolves when the hierarchy is shown (rejects with the load error). */
    ready: null,
    timings,
    /** Numbers of the loaded hierarchy. */
    info() {
        const h = state.h;
        return { numVertices: h.numVertices, levels: h.levels.length, attributes: h.attributes.map(({ name, width }) => ({ name, width })) };
    },
    /** Shows M^k, 0 <= k <= K (the level slider calls it). */
    setLevel(k) {
        k = Number(k);
        if (!Number.isInteger(k) || k < 0 || k > state.h.levels.length) throw new Error(`level ${k} is outside 0..${state.h.levels.length}`);
        state.level = k;
        refresh({ levelChanged: true });
    },
    /** Sets the gain of detail level k (0..K-1; the gain sliders call it). */
    setGain(k, g) {
        if (!(k >= 0 && k < state.h.levels.length) || !Number.isFinite(g)) throw new Error(`bad gain ${g} for level ${k}`);
        state.gains[k] = g;
        $(`gain${k}`).value = String(g);
        $(`gainval${k}`).textContent = g.toFixed(2);
        refresh();
    },
    /** Sets all gains at once (missing levels: 1). */
    setGains(gs) {
        for (let k = 0; k < state.gains.length; k++) {
            state.gains[k] = k < gs.length ? gs[k] : 1;
            $(`gain${k}`).value = String(state.gains[k]);
            $(`gainval${k}`).textContent = state.gains[k].toFixed(2);
        }
        refresh();
    },
    /** Colours by a width-1 attribute, `detail |d| of ATTR`, or '(none)'. */
    setColor(name) {
        if (name !== NONE && !name.startsWith(DETAIL)) {
            if (attribute(name).width !== 1) throw new Error(`attribute '${name}' is not a scalar`);
        } else if (name.startsWith(DETAIL)) attribute(name.slice(DETAIL.length));
        state.color = name;
        $('color').value = name;
        refresh({ gainsChanged: state.filterProperty });
    },
    setColormap(name) {
        if (!(name in COLORMAPS)) throw new Error(`unknown colormap '${name}'`);
        state.colormap = name;
        $('colormap').value = name;
        refresh({ gainsChanged: false });
    },
    /** Whether the gains also apply to the colour property (as reconstruct --attributes). */
    setFilterProperty(on) {
        state.filterProperty = !!on;
        $('filterprop').checked = state.filterProperty;
        refresh();
    },
    /** Selects vertex v (M^0 index; -1: none) and shows its values. */
    pickVertex(v) {
        state.picked = v;
        showPick();
        render();
        return v >= 0 ? pickInfo(v) : null;
    },
    /** The vertex under client coordinates (x, y), or -1. */
    vertexAt: (x, y) => pickAt(x, y),
    /** Text of the picked-vertex panel. */
    pickText: () => $('pick').textContent,
    /**
     * Current reconstructed values of attribute `name` at the vertices of the current level,
     * in increasing M^0 index order (the vertex order of `molmra reconstruct --level k`).
     */
    values(name) {
        const a = attribute(name);
        ensure(components(name));
        const verts = levelVertices(state.h, state.level);
        const out = new Float64Array(verts.length * a.width);
        const nc = state.h.nc;
        for (let i = 0; i < verts.length; i++)
            for (let c = 0; c < a.width; c++) out[i * a.width + c] = state.values[verts[i] * nc + a.offset + c];
        return out;
    },
    /**
     * Faces of the current level, three vertex numbers each, the vertices numbered compactly
     * as values() orders them (the numbering of `molmra reconstruct --level k`).
     */
    faces() {
        const verts = levelVertices(state.h, state.level);
        const faces = levelFaces(state.h, state.level);
        const out = new Uint32Array(faces.length);
        for (let i = 0; i < faces.length; i++) out[i] = rank(verts, faces[i]);
        return out;
    },
    /** |d| of attribute `name` at the current level, per vertex of M^0 (detail_magnitudes()). */
    detailMagnitudes(name) {
        if (state.level >= state.h.levels.length) throw new Error('the base level has no details');
        return detailMagnitudes(state.h, state.level, attribute(name));
    },
    /** Vertex and face counts of the current level. */
    counts: () => ({ vertices: levelVertices(state.h, state.level).length, faces: levelFaces(state.h, state.level).length / 3 }),
    /** Renders and returns the canvas pixels {width, height, rgba (base64, bottom row first)}. */
    snapshot() {
        render();
        const gl = three.renderer.getContext();
        const w = gl.drawingBufferWidth, ht = gl.drawingBufferHeight;
        const px = new Uint8Array(4 * w * ht);
        gl.readPixels(0, 0, w, ht, gl.RGBA, gl.UNSIGNED_BYTE, px);
        let s = '';
        for (let i = 0; i < px.length; i += 0x8000) s += String.fromCharCode.apply(null, px.subarray(i, i + 0x8000));
        return { width: w, height: ht, rgba: btoa(s) };
    },
};
// Every method applies the pending slider moves first, so that it sees what the UI shows.
for (const [key, fn] of Object.entries(api))
    if (typeof fn === 'function')
        api[key] = (...args) => {
            if (pendingUi.size) flushUi();
            return fn(...args);
        };
window.molmraViewer = api;

async function start() {
    const t0 = performance.now();
    const title = document.title || 'molmra hierarchy';
    $('title').textContent = title;
    const buffer = await embeddedHierarchy();
    timings.decode = performance.now() - t0;
    const t1 = performance.now();
    state.h = parseHierarchy(buffer);
    timings.parse = performance.now() - t1;
    state.gains = new Float64Array(state.h.levels.length).fill(1);
    setupScene();
    buildControls();
    refresh({ levelChanged: true });
    frameCamera();
    render();
    timings.load = performance.now() - t0;
    timings.sinceNavigation = performance.now();
    const h = state.h;
    $('status').textContent = `${h.numVertices.toLocaleString('en')} vertices, ${h.levels.length} detail levels, ` +
        `${h.attributes.length} attributes; loaded in ${Math.round(timings.load)} ms`;
}

api.ready = start().catch((e) => {
    $('error').textContent = `molmra viewer: ${e.message}`;
    $('status').textContent = 'failed';
    throw e;
});
