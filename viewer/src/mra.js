// Reader of the molmra hierarchy file (.mra, version 2), exactly as docs/format.md documents
// it: header, section table, CRC-32 per section, META/BASE/LEVL and the seven data sections
// (all levels concatenated, level 0 first). Arrays are typed-array views into the file's
// buffer where aligned (the version-2 writer aligns them), copies otherwise.

const MAGIC = [0x89, 0x4d, 0x52, 0x41, 0x0d, 0x0a, 0x1a, 0x0a];
const KNOWN = ['META', 'BASE', 'LEVL', 'ROWS', 'SPLT', 'FLAG', 'OFFS', 'RING', 'WGHT', 'DETL'];
const LITTLE = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;

let crcTable = null;

/** CRC-32 (zlib's crc32(): reflected 0xEDB88320, initial value and final XOR 0xFFFFFFFF). */
export function crc32(bytes) {
    if (!crcTable) {
        // slicing-by-4 tables
        crcTable = new Uint32Array(4 * 256);
        for (let i = 0; i < 256; i++) {
            let c = i;
            for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
            crcTable[i] = c >>> 0;
        }
        for (let i = 0; i < 256; i++)
            for (let t = 1; t < 4; t++) {
                const p = crcTable[(t - 1) * 256 + i];
                crcTable[t * 256 + i] = (crcTable[p & 0xff] ^ (p >>> 8)) >>> 0;
            }
    }
    const T = crcTable;
    let c = 0xffffffff;
    const n = bytes.length;
    let i = 0;
    for (; i + 4 <= n; i += 4) {
        c ^= bytes[i] | (bytes[i + 1] << 8) | (bytes[i + 2] << 16) | (bytes[i + 3] << 24);
        c =
            T[768 + (c & 0xff)] ^
            T[512 + ((c >>> 8) & 0xff)] ^
            T[256 + ((c >>> 16) & 0xff)] ^
            T[(c >>> 24) & 0xff];
    }
    for (; i < n; i++) c = T[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
    return (c ^ 0xffffffff) >>> 0;
}

function fail(msg) {
    throw new Error(`hierarchy: ${msg}`);
}

// A typed array of `count` elements of type `Type` at byte `offset` of `buffer`.
function view(Type, buffer, offset, count) {
    if (LITTLE && offset % Type.BYTES_PER_ELEMENT === 0) return new Type(buffer, offset, count);
    const out = new Type(count);
    const dv = new DataView(buffer, offset, count * Type.BYTES_PER_ELEMENT);
    const size = Type.BYTES_PER_ELEMENT;
    for (let i = 0; i < count; i++) {
        if (Type === Float64Array) out[i] = dv.getFloat64(i * size, true);
        else if (Type === Float32Array) out[i] = dv.getFloat32(i * size, true);
        else if (Type === Uint32Array) out[i] = dv.getUint32(i * size, true);
        else out[i] = dv.getUint8(i);
    }
    return out;
}

/**
 * Parses the bytes of a .mra file (an ArrayBuffer). Returns
 * { numVertices, cost, weights, attributes: [{name, width, type, offset}], nc,
 *   base: {vertices, faces, values}, levels: [{rows, removed, parent, left, right, closed,
 *   scheme, offsets, ring, weights, details}] }, the fields named as in molmra::Hierarchy.
 * Throws an Error naming what is wrong (checks of docs/format.md "What a reader checks",
 * steps 1-5, and the index ranges the viewer relies on).
 * checkCrc: true checks the CRC-32 of every section; 'auto' (default) does so for files up to
 * CRC_ALL_MAX bytes and only for META, BASE and LEVL above (the embedded copy has passed
 * gzip's CRC-32 of the whole file already; CRC-32 in JavaScript runs at a few hundred MB/s).
 */
export const CRC_ALL_MAX = 64 * 1024 * 1024;
export function parseHierarchy(buffer, { checkCrc = 'auto' } = {}) {
    const bytes = new Uint8Array(buffer);
    const dv = new DataView(buffer);
    if (bytes.length < 8 || MAGIC.some((m, i) => bytes[i] !== m)) {
        if (bytes.length >= 7 && bytes[4] === 0x0a && bytes[1] === 0x4d)
            fail('line endings were converted');
        fail('not a molmra hierarchy file');
    }
    if (bytes.length < 24) fail('truncated');
    const u32 = (o) => dv.getUint32(o, true);
    if (u32(12) === 0x04030201) fail('written big-endian, not supported');
    if (u32(12) !== 0x01020304) fail('bad endianness marker');
    const version = u32(8);
    if (version > 2) fail(`version ${version} is newer than this viewer supports (2)`);
    if (version === 0) fail('version 0 (file corrupt)');
    if (version === 1) fail('version 1 (double-precision weights) is no longer read: decompose again');
    if (u32(20) !== 0) fail('unknown flags');
    const count = u32(16);
    const tableEnd = 24 + 28 * count;
    if (tableEnd > bytes.length) fail('truncated');
    const sec = {};
    for (let e = 0; e < count; e++) {
        const o = 24 + 28 * e;
        const tag = String.fromCharCode(...bytes.subarray(o, o + 4));
        const off = Number(dv.getBigUint64(o + 4, true));
        const size = Number(dv.getBigUint64(o + 12, true));
        const crc = u32(o + 20);
        if (u32(o + 24) !== 0) fail(`section ${tag}: reserved field not 0`);
        if (size > 0 && off < tableEnd) fail(`section ${tag} overlaps the header`);
        if (off + size > bytes.length) fail(`section ${tag} extends past the end of the file (truncated)`);
        const small = tag === 'META' || tag === 'BASE' || tag === 'LEVL';
        const crcHere = checkCrc === 'auto' ? bytes.length <= CRC_ALL_MAX || small : checkCrc;
        if (crcHere && crc32(bytes.subarray(off, off + size)) !== crc)
            fail(`section ${tag} checksum mismatch (file corrupt)`);
        if (KNOWN.includes(tag)) {
            if (sec[tag]) fail(`section ${tag} appears twice`);
            sec[tag] = { off, size };
        }
    }
    for (const t of KNOWN) if (!sec[t]) fail(`section ${t} is missing`);

    // META
    const m = sec.META;
    if (m.size < 24) fail('META too short');
    const numVertices = u32(m.off);
    const L = u32(m.off + 4);
    const nc = u32(m.off + 8);
    const cost = u32(m.off + 12);
    const weights = u32(m.off + 16);
    const A = u32(m.off + 20);
    if (cost > 2 || weights > 2) fail('META: option out of range');
    if (A > (m.size - 24) / 12) fail('META: attribute count exceeds the section');
    const attributes = [];
    let p = m.off + 24;
    let sum = 0;
    const decoder = new TextDecoder();
    for (let a = 0; a < A; a++) {
        if (p + 12 > m.off + m.size) fail('META truncated');
        const width = u32(p), type = u32(p + 4), len = u32(p + 8);
        if (width < 1 || width > 64 || type > 7 || len === 0) fail('META: bad attribute');
        if (p + 12 + len > m.off + m.size) fail('META truncated');
        const name = decoder.decode(bytes.subarray(p + 12, p + 12 + len));
        attributes.push({ name, width, type, offset: sum });
        sum += width;
        p += 12 + len;
    }
    if (p !== m.off + m.size) fail('META size mismatch');
    if (sum !== nc || nc > 65536) fail('META: component count mismatch');
    if (!attributes.length || attributes[0].name !== 'position' || attributes[0].width !== 3)
        fail('attribute 0 must be position of width 3');

    // LEVL
    if (sec.LEVL.size !== 12 * L) fail('LEVL size mismatch');
    const counts = [];
    let R = 0, S = 0, N = 0;
    for (let k = 0; k < L; k++) {
        const o = sec.LEVL.off + 12 * k;
        const c = { R: u32(o), S: u32(o + 4), N: u32(o + 8) };
        if (c.S > c.R) fail(`level ${k}: more removed vertices than rows`);
        counts.push(c);
        R += c.R;
        S += c.S;
        N += c.N;
    }
    const expect = { ROWS: 4 * R, SPLT: 16 * S, FLAG: 2 * R, OFFS: 4 * (R + L), RING: 4 * N, WGHT: 4 * N, DETL: 8 * R * nc };
    for (const [t, s] of Object.entries(expect))
        if (sec[t].size !== s) fail(`section ${t} size ${sec[t].size}, expected ${s}`);

    // BASE
    const b = sec.BASE;
    if (b.size < 8) fail('BASE too short');
    const B = u32(b.off), F = u32(b.off + 4);
    if (b.size !== 8 + B * (8 * nc + 4) + 12 * F) fail('BASE size mismatch');
    const base = {
        values: view(Float64Array, buffer, b.off + 8, B * nc),
        vertices: view(Uint32Array, buffer, b.off + 8 + 8 * B * nc, B),
        faces: view(Uint32Array, buffer, b.off + 8 + 8 * B * nc + 4 * B, 3 * F),
    };

    const rows = view(Uint32Array, buffer, sec.ROWS.off, R);
    const splt = view(Uint32Array, buffer, sec.SPLT.off, 4 * S);
    const flag = view(Uint8Array, buffer, sec.FLAG.off, 2 * R);
    const offs = view(Uint32Array, buffer, sec.OFFS.off, R + L);
    const ring = view(Uint32Array, buffer, sec.RING.off, N);
    const wght = view(Float32Array, buffer, sec.WGHT.off, N);
    const detl = view(Float64Array, buffer, sec.DETL.off, R * nc);
    const levels = [];
    let r0 = 0, s0 = 0, n0 = 0, o0 = 0;
    for (let k = 0; k < L; k++) {
        const { R: Rk, S: Sk, N: Nk } = counts[k];
        const rec = splt.subarray(4 * s0, 4 * (s0 + Sk));
        const pick = (f) => {
            const out = new Uint32Array(Sk);
            for (let i = 0; i < Sk; i++) out[i] = rec[4 * i + f];
            return out;
        };
        const fl = flag.subarray(2 * r0, 2 * (r0 + Rk));
        const closed = new Uint8Array(Rk);
        const scheme = new Uint8Array(Rk);
        for (let i = 0; i < Rk; i++) {
            closed[i] = fl[2 * i];
            scheme[i] = fl[2 * i + 1];
        }
        const lv = {
            rows: rows.subarray(r0, r0 + Rk),
            removed: pick(0),
            parent: pick(1),
            left: pick(2),
            right: pick(3),
            closed,
            scheme,
            offsets: offs.subarray(o0, o0 + Rk + 1),
            ring: ring.subarray(n0, n0 + Nk),
            weights: wght.subarray(n0, n0 + Nk),
            details: detl.subarray(r0 * nc, (r0 + Rk) * nc),
        };
        checkLevel(lv, k, numVertices, Nk);
        levels.push(lv);
        r0 += Rk;
        s0 += Sk;
        n0 += Nk;
        o0 += Rk + 1;
    }
    if (L > 0 ? levels[0].rows.length !== numVertices : B !== numVertices)
        fail('num_vertices does not match the finest level');
    for (let i = 0; i < B; i++)
        if (base.vertices[i] >= numVertices || (i > 0 && base.vertices[i] <= base.vertices[i - 1]))
            fail('base vertices not increasing or out of range');
    for (let i = 0; i < 3 * F; i++) if (base.faces[i] >= numVertices) fail('base face out of range');
    return { numVertices, cost, weights, attributes, nc, base, levels };
}

// The index invariants that the synthesis and the faces depend on (a subset of validate()).
function checkLevel(lv, k, n, Nk) {
    const { rows, offsets, ring, removed } = lv;
    for (let i = 0; i < rows.length; i++) {
        if (rows[i] >= n || (i > 0 && rows[i] <= rows[i - 1]))
            fail(`level ${k}: rows not increasing or out of range`);
        if (offsets[i + 1] < offsets[i]) fail(`level ${k}: offsets decrease`);
    }
    if (offsets[0] !== 0 || offsets[rows.length] !== Nk) fail(`level ${k}: bad offsets`);
    for (let j = 0; j < Nk; j++) if (ring[j] >= n) fail(`level ${k}: ring entry out of range`);
    for (let i = 0; i < removed.length; i++)
        if (removed[i] >= n) fail(`level ${k}: removed vertex out of range`);
}
