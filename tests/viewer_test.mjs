// End-to-end test of `molmra view` in a real browser (Debian's chromium driven headless by
// playwright-core; no browser download). Builds a hierarchy with properties and labels with
// the CLI, writes the viewer page, moves the page's level and gain sliders and compares the
// values the page reconstructs with `molmra reconstruct`, checks the canvas pixels and picking.
//   node viewer_test.mjs MOLMRA_BINARY TEST_DATA_DIR VIEWER_DIR
// Environment: MOLMRA_CHROMIUM (default /usr/bin/chromium); MOLMRA_VERBOSE=1 prints every
// check; MOLMRA_VIEWER_MESH=FILE.ply to
// only measure load and reconstruction times on FILE (decomposed first), see docs/viewer.md.
import { execFileSync } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, statSync } from 'node:fs';
import { createRequire } from 'node:module';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { pathToFileURL } from 'node:url';

const [BIN, DATA, VIEWER] = process.argv.slice(2);
if (!BIN || !DATA || !VIEWER) {
    console.error('usage: node viewer_test.mjs MOLMRA_BINARY TEST_DATA_DIR VIEWER_DIR');
    process.exit(2);
}
const { chromium } = createRequire(join(VIEWER, 'package.json'))('playwright-core');
const CHROMIUM = process.env.MOLMRA_CHROMIUM || '/usr/bin/chromium';
const TMP = mkdtempSync(join(tmpdir(), 'molmra-viewer-'));

let pass = 0, failed = 0;
function check(cond, what) {
    if (cond) {
        pass++;
        if (process.env.MOLMRA_VERBOSE) console.log(`ok: ${what}`);
    } else {
        failed++;
        console.log(`FAIL: ${what}`);
    }
}

function molmra(...args) {
    return execFileSync(BIN, args, { encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
}

// --- a small PLY reader (ascii and binary little-endian, as molmra writes them) -----------
const PLY_TYPES = {
    char: ['getInt8', 1], int8: ['getInt8', 1], uchar: ['getUint8', 1], uint8: ['getUint8', 1],
    short: ['getInt16', 2], int16: ['getInt16', 2], ushort: ['getUint16', 2], uint16: ['getUint16', 2],
    int: ['getInt32', 4], int32: ['getInt32', 4], uint: ['getUint32', 4], uint32: ['getUint32', 4],
    float: ['getFloat32', 4], float32: ['getFloat32', 4], double: ['getFloat64', 8], float64: ['getFloat64', 8],
};

function readPly(path) {
    const buf = readFileSync(path);
    const end = buf.indexOf('end_header\n');
    if (end < 0) throw new Error(`${path}: no PLY header`);
    const header = buf.subarray(0, end).toString('latin1').split('\n');
    const elements = [];
    let format = '';
    for (const line of header) {
        const w = line.trim().split(/\s+/);
        if (w[0] === 'format') format = w[1];
        else if (w[0] === 'element') elements.push({ name: w[1], count: Number(w[2]), props: [] });
        else if (w[0] === 'property' && w[1] === 'list')
            elements.at(-1).props.push({ list: true, countType: w[2], type: w[3], name: w[4] });
        else if (w[0] === 'property') elements.at(-1).props.push({ type: w[1], name: w[2] });
    }
    const out = {};
    let pos = end + 'end_header\n'.length;
    const dv = new DataView(buf.buffer, buf.byteOffset, buf.byteLength);
    const tokens = format === 'ascii' ? buf.subarray(pos).toString('latin1').trim().split(/\s+/) : null;
    let t = 0;
    const read = (type) => {
        if (tokens) return Number(tokens[t++]);
        const [get, size] = PLY_TYPES[type];
        const v = dv[get](pos, true);
        pos += size;
        return v;
    };
    if (!tokens && format !== 'binary_little_endian') throw new Error(`${path}: PLY format ${format}`);
    for (const e of elements) {
        const cols = {};
        for (const p of e.props) cols[p.name] = [];
        for (let i = 0; i < e.count; i++)
            for (const p of e.props) {
                if (p.list) {
                    const n = read(p.countType);
                    for (let j = 0; j < n; j++) cols[p.name].push(read(p.type));
                } else cols[p.name].push(read(p.type));
            }
        out[e.name] = { count: e.count, cols };
    }
    return out;
}

function plyPositions(ply) {
    const { x, y, z } = ply.vertex.cols;
    const out = new Float64Array(3 * x.length);
    for (let i = 0; i < x.length; i++) (out[3 * i] = x[i]), (out[3 * i + 1] = y[i]), (out[3 * i + 2] = z[i]);
    return out;
}

function diagonal(p) {
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < p.length; i += 3)
        for (let c = 0; c < 3; c++) (lo[c] = Math.min(lo[c], p[i + c])), (hi[c] = Math.max(hi[c], p[i + c]));
    return Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
}

function maxAbsDiff(a, b) {
    if (a.length !== b.length) return Infinity;
    let m = 0;
    for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
    return m;
}

// Oriented triangles as a sorted list of canonical strings (rotated to the smallest index).
function faceSet(flat) {
    const out = [];
    for (let i = 0; i < flat.length; i += 3) {
        let f = [flat[i], flat[i + 1], flat[i + 2]];
        const m = f.indexOf(Math.min(...f));
        f = [f[m], f[(m + 1) % 3], f[(m + 2) % 3]];
        out.push(f.join(','));
    }
    return out.sort();
}

// Pixel statistics of a molmraViewer.snapshot(): fraction of non-background pixels, and the
// fraction of those that are clearly coloured (red and blue channels differ by > 40).
function pixelStats(snap) {
    const px = Buffer.from(snap.rgba, 'base64');
    let covered = 0, coloured = 0, sum = 0;
    for (let i = 0; i < px.length; i += 4) {
        const [r, g, b] = [px[i], px[i + 1], px[i + 2]];
        if (r > 250 && g > 250 && b > 250) continue; // the white background
        covered++;
        sum += r + g + b;
        if (Math.abs(r - b) > 40) coloured++;
    }
    const n = px.length / 4;
    return { covered: covered / n, coloured: covered ? coloured / covered : 0, mean: covered ? sum / (3 * covered) : 0 };
}

async function openPage(html) {
    // a fresh profile (playwright's form of --user-data-dir)
    const browser = await chromium.launchPersistentContext(mkdtempSync(join(TMP, 'profile-')), {
        executablePath: CHROMIUM,
        headless: true,
        viewport: { width: 1000, height: 700 },
        // WebGL without a GPU: SwiftShader through ANGLE
        args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
            '--disable-background-networking', '--disable-component-update', '--disable-sync',
            '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
    });
    const page = browser.pages()[0] || (await browser.newPage());
    const errors = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    page.on('console', (m) => m.type() === 'error' && errors.push(m.text()));
    // the page must not need the network
    const requests = [];
    page.on('request', (r) => !r.url().startsWith('file:') && !r.url().startsWith('data:') && !r.url().startsWith('blob:') && requests.push(r.url()));
    await page.goto('file://' + html);
    await page.evaluate(() => window.molmraViewer.ready);
    return { browser, page, errors, requests };
}

async function readBack(page, name) {
    return Float64Array.from(await page.evaluate((n) => Array.from(window.molmraViewer.values(n)), name));
}

// Moves a range input the way a person does: playwright's fill sets the value and dispatches
// the input and change events, which the page's listeners turn into setLevel / setGain.
// The page applies slider moves once per animation frame: wait for the next one.
async function slide(page, selector, value) {
    await page.fill(selector, String(value));
    await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => setTimeout(resolve, 0))));
}

// --- measurement mode (docs/viewer.md) ----------------------------------------------------
async function measure(mesh) {
    molmra('decompose', mesh, '-o', join(TMP, 'big.mra'), '--quiet');
    const t0 = performance.now();
    molmra('view', join(TMP, 'big.mra'), '-o', join(TMP, 'big.html'), '--quiet');
    const writeMs = performance.now() - t0;
    const { browser, page, errors } = await openPage(join(TMP, 'big.html'));
    const t = await page.evaluate(() => window.molmraViewer.timings);
    const n = await page.evaluate(() => window.molmraViewer.info());
    const gains = [];
    for (let i = 0; i < 5; i++) {
        await slide(page, '#gain1', (1.2 + 0.1 * i).toFixed(2));
        gains.push(await page.evaluate(() => ({ ...window.molmraViewer.timings })));
    }
    const box = await page.locator('#view canvas').boundingBox();
    await page.mouse.click(box.x + box.width / 2, box.y + box.height / 2);
    const pick = await page.evaluate(() => window.molmraViewer.timings.pick);
    const levels = [];
    for (const k of [1, 2, 0]) {
        await slide(page, '#level', k);
        levels.push(await page.evaluate(() => window.molmraViewer.timings.update));
    }
    await page.screenshot({ path: join(TMP, 'big.png') });
    const size = statSync(join(TMP, 'big.html')).size;
    const mra = statSync(join(TMP, 'big.mra')).size;
    console.log(JSON.stringify({ vertices: n.numVertices, levels: n.levels, mraBytes: mra, pageBytes: size,
        pageBytesPerVertex: size / n.numVertices, molmraViewMs: writeMs, load: t,
        gainUpdates: gains.map((g) => ({ reconstruct: g.reconstruct, geometry: g.geometry, colors: g.colors, update: g.update })),
        pickMs: pick, levelUpdatesMs: levels, errors }, null, 1));
    await browser.close();
    for (const f of ['big.mra', 'big.html']) rmSync(join(TMP, f));
    console.log(`screenshot: ${join(TMP, 'big.png')}`);
}

// --- the test -------------------------------------------------------------------------------
async function main() {
    if (process.env.MOLMRA_VIEWER_MESH) return measure(process.env.MOLMRA_VIEWER_MESH);
    check(existsSync(CHROMIUM), `${CHROMIUM} exists (scripts/install-deps.sh installs chromium)`);

    // A surface with labels (atom_serial, residue_number, chain_index) and curvatures.
    const cif = join(DATA, 'structures', '1ubq.cif');
    molmra('surface', cif, '-o', join(TMP, 's.ply'), '--spacing', '1.0', '--quiet');
    molmra('properties', join(TMP, 's.ply'), '-o', join(TMP, 'p.ply'), '--curvature', '--quiet');
    molmra('decompose', join(TMP, 'p.ply'), '-o', join(TMP, 'h.mra'), '--quiet');
    const K = JSON.parse(molmra('info', '--json', join(TMP, 'h.mra'))).levels;
    check(K >= 4, `the hierarchy has ${K} >= 4 detail levels`);
    const LEVEL = Math.min(3, K);
    const GAINS = [0.3, 1.7];
    const gainsArg = GAINS.join(',');
    // C++ references
    const ref = {
        exact: readPly((molmra('reconstruct', join(TMP, 'h.mra'), '-o', join(TMP, 'r0.ply'), '--quiet'), join(TMP, 'r0.ply'))),
        gains: readPly((molmra('reconstruct', join(TMP, 'h.mra'), '-o', join(TMP, 'rg.ply'), '--gains', gainsArg, '--quiet'), join(TMP, 'rg.ply'))),
        level: readPly((molmra('reconstruct', join(TMP, 'h.mra'), '-o', join(TMP, 'rl.ply'), '--level', String(LEVEL), '--quiet'), join(TMP, 'rl.ply'))),
        levelGains: readPly((molmra('reconstruct', join(TMP, 'h.mra'), '-o', join(TMP, 'rlg.ply'), '--level', String(LEVEL), '--gains', gainsArg, '--quiet'), join(TMP, 'rlg.ply'))),
        filtered: readPly((molmra('reconstruct', join(TMP, 'h.mra'), '-o', join(TMP, 'rf.ply'), '--gains', gainsArg, '--attributes', 'position,curvature_mean', '--quiet'), join(TMP, 'rf.ply'))),
    };
    const tol = 1e-9 * diagonal(plyPositions(ref.exact));
    // the cases differ from each other (else a slider that did nothing would pass)
    check(maxAbsDiff(plyPositions(ref.gains), plyPositions(ref.exact)) > 1e4 * tol, 'the gains change the reference');
    check(maxAbsDiff(ref.filtered.vertex.cols.curvature_mean, ref.gains.vertex.cols.curvature_mean) > 0, '--attributes changes the reference');
    check(ref.level.vertex.count < ref.exact.vertex.count, `level ${LEVEL} is coarser`);

    // the page's reader (viewer/src/mra.js) on the file itself, intact and damaged
    const { parseHierarchy } = await import(pathToFileURL(join(VIEWER, 'src', 'mra.js')).href);
    const mraBytes = readFileSync(join(TMP, 'h.mra'));
    const asBuffer = (b) => b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength);
    const parsed = parseHierarchy(asBuffer(mraBytes), { checkCrc: true });
    check(parsed.levels.length === K && parsed.numVertices === ref.exact.vertex.count, 'mra.js reads the file');
    const throwsLike = (bytes, pattern) => {
        try {
            parseHierarchy(asBuffer(bytes), { checkCrc: true });
            return false;
        } catch (e) {
            return pattern.test(e.message);
        }
    };
    const flipped = Buffer.from(mraBytes);
    flipped[400] ^= 0xff; // inside DETL, the first section
    check(throwsLike(flipped, /DETL checksum mismatch/), 'mra.js: a flipped byte is a checksum mismatch');
    check(throwsLike(mraBytes.subarray(0, 300), /truncated/), 'mra.js: a truncated file');
    check(throwsLike(Buffer.from('ply\nformat ascii 1.0\n'), /not a molmra hierarchy/), 'mra.js: a foreign file');

    molmra('view', join(TMP, 'h.mra'), '-o', join(TMP, 'v.html'), '--title', 'ubiquitin <test>', '--quiet');
    check(existsSync(join(TMP, 'v.html')), 'molmra view wrote the page');
    const { browser, page, errors, requests } = await openPage(join(TMP, 'v.html'));
    check((await page.title()) === 'ubiquitin <test>', 'page title (escaped in HTML, shown as given)');
    const info = await page.evaluate(() => window.molmraViewer.info());
    check(info.levels === K && info.numVertices === ref.exact.vertex.count, `page hierarchy: ${info.numVertices} vertices, ${info.levels} levels`);
    for (const a of ['position', 'curvature_mean', 'residue_number'])
        check(info.attributes.some((x) => x.name === a), `page has attribute ${a}`);
    check((await page.getAttribute('#level', 'max')) === String(K), 'level slider runs 0..K');
    check((await page.locator('#gains input[type=range]').count()) === K, 'one gain slider per detail level');

    // compares the page's current values with a reference PLY
    async function compare(ply, what) {
        const p = await readBack(page, 'position');
        const d = maxAbsDiff(p, plyPositions(ply));
        check(d <= tol, `${what}: positions max |diff| ${d} <= ${tol}`);
        const c = await readBack(page, 'curvature_mean');
        const dc = maxAbsDiff(c, Float64Array.from(ply.vertex.cols.curvature_mean));
        check(dc <= 1e-9 * Math.max(1, ...c.map(Math.abs)), `${what}: curvature_mean max |diff| ${dc}`);
        const counts = await page.evaluate(() => window.molmraViewer.counts());
        check(counts.vertices === ply.vertex.count && counts.faces === ply.face.count,
            `${what}: ${counts.vertices} vertices / ${counts.faces} faces, reconstruct has ${ply.vertex.count} / ${ply.face.count}`);
        const faces = Array.from(await page.evaluate(() => Array.from(window.molmraViewer.faces())));
        const same = faceSet(faces).join(';') === faceSet(ply.face.cols.vertex_indices).join(';');
        check(same, `${what}: the same oriented faces as reconstruct`);
    }

    // level 0, gains 1: the exact reconstruction
    await compare(ref.exact, 'level 0, gains 1');
    const none = pixelStats(await page.evaluate(() => window.molmraViewer.snapshot()));
    check(none.covered > 0.05 && none.covered < 0.9, `surface covers ${(100 * none.covered).toFixed(1)}% of the canvas`);
    check(none.coloured < 0.01, `uncoloured surface is grey (${(100 * none.coloured).toFixed(2)}% coloured)`);

    // colour by a property: the pixels change
    await page.selectOption('#color', 'curvature_mean');
    const col = pixelStats(await page.evaluate(() => window.molmraViewer.snapshot()));
    check(col.coloured > 0.2, `coloured by curvature_mean: ${(100 * col.coloured).toFixed(1)}% of the surface pixels coloured`);
    check(Math.abs(col.covered - none.covered) < 0.02, 'colouring keeps the silhouette');
    check((await page.textContent('#barhi')).includes('coolwarm'), 'curvature gets the diverging map (auto)');
    await page.selectOption('#colormap', 'viridis');
    const vir = pixelStats(await page.evaluate(() => window.molmraViewer.snapshot()));
    check(Math.abs(vir.mean - col.mean) > 3 || Math.abs(vir.coloured - col.coloured) > 0.05, 'the colour map changes the pixels');

    // picking: a click on the middle of the surface shows the vertex and its residue
    const box = await page.locator('#view canvas').boundingBox();
    const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
    const v = await page.evaluate(([x, y]) => window.molmraViewer.vertexAt(x, y), [cx, cy]);
    check(v >= 0, `a vertex under the canvas centre (${v})`);
    await page.mouse.click(cx, cy);
    const text = await page.textContent('#pick');
    const resnum = ref.exact.vertex.cols.residue_number[v];
    check(text.includes(`vertex ${v}`) && text.includes(`residue ${resnum}`), `pick shows vertex ${v}, residue ${resnum}: ${text.split('\n').slice(0, 2).join(' / ')}`);

    // the gain sliders, then the level slider
    await slide(page, '#gain0', GAINS[0]);
    await slide(page, '#gain1', GAINS[1]);
    await compare(ref.gains, `gains ${gainsArg}`);
    const g = pixelStats(await page.evaluate(() => window.molmraViewer.snapshot()));
    check(g.covered > 0.05, 'filtered surface still drawn');
    await slide(page, '#level', LEVEL);
    check((await page.textContent('#levelval')) === String(LEVEL), 'level label follows the slider');
    await compare(ref.levelGains, `level ${LEVEL}, gains ${gainsArg}`);
    await page.click('#resetgains');
    await compare(ref.level, `level ${LEVEL}, gains 1`);
    const lv = pixelStats(await page.evaluate(() => window.molmraViewer.snapshot()));
    check(lv.covered > 0.05 && Math.abs(lv.covered - none.covered) < 0.1, `level ${LEVEL} covers ${(100 * lv.covered).toFixed(1)}%`);

    // gains on the colour property too (reconstruct --attributes position,curvature_mean)
    await slide(page, '#level', 0);
    await page.check('#filterprop');
    await page.selectOption('#color', 'curvature_mean');
    await slide(page, '#gain0', GAINS[0]);
    await slide(page, '#gain1', GAINS[1]);
    await compare(ref.filtered, 'gains on position and curvature_mean');

    // detail-magnitude view: |d| of level k as detail_magnitudes() (molmra details --level k)
    await page.click('#resetgains');
    await slide(page, '#level', 1);
    await page.selectOption('#color', 'detail |d| of position');
    molmra('details', join(TMP, 'h.mra'), '-o', join(TMP, 'd1.ply'), '--level', '1', '--quiet');
    const d1 = readPly(join(TMP, 'd1.ply')).vertex.cols.detail_position;
    const mags = await page.evaluate(() => Array.from(window.molmraViewer.detailMagnitudes('position')));
    let dm = 0;
    for (let i = 0; i < d1.length; i++) dm = Math.max(dm, Math.abs(d1[i] - mags[i]) / Math.max(1e-30, Math.abs(d1[i])));
    check(mags.length === d1.length && dm < 1e-6, `detail magnitudes of level 1 match molmra details (float32 in the PLY), max rel diff ${dm}`);
    const det = pixelStats(await page.evaluate(() => window.molmraViewer.snapshot()));
    check(det.covered > 0.05, 'detail view drawn');

    check(errors.length === 0, `no page errors: ${errors.join(' | ')}`);
    check(requests.length === 0, `no network requests: ${requests.join(' ')}`);
    await browser.close();
}

try {
    await main();
} catch (e) {
    failed++;
    console.log(`FAIL: ${e.stack || e}`);
} finally {
    if (!process.env.MOLMRA_VIEWER_MESH) rmSync(TMP, { recursive: true, force: true });
}
if (!process.env.MOLMRA_VIEWER_MESH) console.log(`${pass} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
