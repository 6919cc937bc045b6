// Synthesis, level faces and detail magnitudes: the same arithmetic, in the same order, as
// src/reconstruct.cpp (detail::synthesize, detail::level_faces) and src/details.cpp, on
// Float64Arrays, so that unit gains give the decomposed values back bit for bit.

/**
 * Per level: the row indices of the removed vertices (phase 1 of the synthesis) and of the
 * survivors (phase 2), in row order, as detail::synthesize splits them. Cached on the level.
 */
function phases(h, k) {
    const L = h.levels[k];
    if (L.newRows) return L;
    const mark = new Uint8Array(h.numVertices);
    for (let i = 0; i < L.removed.length; i++) mark[L.removed[i]] = 1;
    const nrows = L.rows.length;
    const nnew = L.removed.length;
    L.newRows = new Uint32Array(nnew);
    L.oldRows = new Uint32Array(nrows - nnew);
    let a = 0, b = 0;
    for (let i = 0; i < nrows; i++) {
        if (mark[L.rows[i]]) L.newRows[a++] = i;
        else L.oldRows[b++] = i;
    }
    if (a !== nnew) throw new Error(`hierarchy: level ${k}: removed vertices are not rows`);
    return L;
}

/**
 * Component mask of the named attributes (1: gains apply), "position" if none are named,
 * as detail::filter_mask.
 */
export function filterMask(h, names) {
    const mask = new Uint8Array(h.nc);
    const use = names && names.length ? names : ['position'];
    for (const name of use) {
        const a = h.attributes.find((x) => x.name === name);
        if (!a) throw new Error(`no attribute '${name}'`);
        for (let c = 0; c < a.width; c++) mask[a.offset + c] = 1;
    }
    return mask;
}

/**
 * Values at the vertices of M^level (numVertices x nc, vertex-major; entries of vertices not
 * in M^level, and components not in `comps`, are left unspecified), with gain `gains[k]`
 * (missing: 1) on the components where `mask` is 1. Components are independent in the
 * synthesis, so `comps` (component indices, default all) computes only those, with the same
 * results. `out` (a Float64Array of numVertices * nc) is reused when given. Throws for a
 * level outside 0..K.
 */
export function synthesize(h, level, gains, mask, out, comps) {
    const nc = h.nc;
    const K = h.levels.length;
    if (!(level >= 0 && level <= K)) throw new Error(`level ${level} is outside 0..${K}`);
    const n = h.numVertices * nc;
    const val = out && out.length === n ? out : new Float64Array(n);
    const todo = new Set(comps ?? Array.from({ length: nc }, (_, c) => c));
    // positions as one pass of three components, the others one by one
    const passes = [];
    if (todo.has(0) && todo.has(1) && todo.has(2)) {
        passes.push(0);
        for (const c of [0, 1, 2]) todo.delete(c);
    }
    const single = [...todo].sort((a, b) => a - b);
    const bv = h.base.vertices, bvals = h.base.values;
    const cs = passes.length ? [0, 1, 2, ...single] : single;
    for (let i = 0; i < bv.length; i++) for (const c of cs) val[bv[i] * nc + c] = bvals[i * nc + c];
    const gainOf = (k, c) => (!mask || mask[c] ? (k < gains.length ? gains[k] : 1.0) : 1.0);
    for (let k = K - 1; k >= level; k--) {
        const L = phases(h, k);
        if (passes.length) relax3(L, nc, val, gainOf(k, 0), gainOf(k, 1), gainOf(k, 2));
        for (const c of single) relax1(L, nc, c, val, gainOf(k, c));
    }
    return val;
}

// One level of the synthesis of components 0..2: f = g d_i + sum_j w_ij f_j per component in
// ring order (the C++ loop order); new vertices first (their rings hold survivors only),
// then the survivors from their rings (now including the new vertices) into a copy.
function relax3(L, nc, val, g0, g1, g2) {
    const { rows, offsets, ring, weights, details, newRows, oldRows } = L;
    for (let t = 0; t < newRows.length; t++) {
        const i = newRows[t];
        const d = i * nc;
        let f0 = g0 * details[d], f1 = g1 * details[d + 1], f2 = g2 * details[d + 2];
        for (let j = offsets[i], e = offsets[i + 1]; j < e; j++) {
            const w = weights[j], q = ring[j] * nc;
            f0 += w * val[q];
            f1 += w * val[q + 1];
            f2 += w * val[q + 2];
        }
        const at = rows[i] * nc;
        val[at] = f0;
        val[at + 1] = f1;
        val[at + 2] = f2;
    }
    const tmp = scratch(3 * oldRows.length);
    for (let t = 0; t < oldRows.length; t++) {
        const i = oldRows[t];
        const d = i * nc;
        let f0 = g0 * details[d], f1 = g1 * details[d + 1], f2 = g2 * details[d + 2];
        for (let j = offsets[i], e = offsets[i + 1]; j < e; j++) {
            const w = weights[j], q = ring[j] * nc;
            f0 += w * val[q];
            f1 += w * val[q + 1];
            f2 += w * val[q + 2];
        }
        tmp[3 * t] = f0;
        tmp[3 * t + 1] = f1;
        tmp[3 * t + 2] = f2;
    }
    for (let t = 0; t < oldRows.length; t++) {
        const at = rows[oldRows[t]] * nc;
        val[at] = tmp[3 * t];
        val[at + 1] = tmp[3 * t + 1];
        val[at + 2] = tmp[3 * t + 2];
    }
}

// The same for the single component c.
function relax1(L, nc, c, val, g) {
    const { rows, offsets, ring, weights, details, newRows, oldRows } = L;
    for (let t = 0; t < newRows.length; t++) {
        const i = newRows[t];
        let f = g * details[i * nc + c];
        for (let j = offsets[i], e = offsets[i + 1]; j < e; j++) f += weights[j] * val[ring[j] * nc + c];
        val[rows[i] * nc + c] = f;
    }
    const tmp = scratch(oldRows.length);
    for (let t = 0; t < oldRows.length; t++) {
        const i = oldRows[t];
        let f = g * details[i * nc + c];
        for (let j = offsets[i], e = offsets[i + 1]; j < e; j++) f += weights[j] * val[ring[j] * nc + c];
        tmp[t] = f;
    }
    for (let t = 0; t < oldRows.length; t++) val[rows[oldRows[t]] * nc + c] = tmp[t];
}

let scratchBuffer = new Float64Array(0);
function scratch(n) {
    if (scratchBuffer.length < n) scratchBuffer = new Float64Array(n);
    return scratchBuffer;
}

/** Vertices of M^k (M^0 indices, increasing): the rows of level k, or the base vertices. */
export function levelVertices(h, k) {
    return k === h.levels.length ? h.base.vertices : h.levels[k].rows;
}

/**
 * Faces of M^k (M^0 indices, 3 per face) as detail::level_faces: for row v with ring
 * (a_0..a_n-1), faces (v, a_j, a_j+1), cyclic when closed, kept where v is the smallest
 * index. The base mesh has its own faces. Cached on the level.
 */
export function levelFaces(h, k) {
    if (k === h.levels.length) return h.base.faces;
    const L = h.levels[k];
    if (L.faces) return L.faces;
    const { rows, offsets, ring, closed } = L;
    let out = new Uint32Array(Math.max(16, Math.ceil(ring.length / 3) * 3 + 12));
    let m = 0;
    for (let i = 0; i < rows.length; i++) {
        const v = rows[i];
        const b = offsets[i], n = offsets[i + 1] - b;
        const pairs = closed[i] ? n : n > 0 ? n - 1 : 0;
        for (let j = 0; j < pairs; j++) {
            const a = ring[b + j], c = ring[b + ((j + 1) % n)];
            if (v < a && v < c) {
                if (m + 3 > out.length) {
                    const bigger = new Uint32Array(out.length * 2);
                    bigger.set(out);
                    out = bigger;
                }
                out[m++] = v;
                out[m++] = a;
                out[m++] = c;
            }
        }
    }
    L.faces = out.slice(0, m);
    return L.faces;
}

/**
 * |d| of attribute `a`'s components at detail level k, one value per vertex of M^0 (0 at
 * vertices not in M^k), as detail_magnitudes() of reconstruct.hpp.
 */
export function detailMagnitudes(h, k, a) {
    const L = h.levels[k];
    const out = new Float64Array(h.numVertices);
    const nc = h.nc;
    for (let i = 0; i < L.rows.length; i++) {
        let s = 0;
        for (let c = 0; c < a.width; c++) {
            const d = L.details[i * nc + a.offset + c];
            s += d * d;
        }
        out[L.rows[i]] = Math.sqrt(s);
    }
    return out;
}
